"""Custom splits from a YAML or JSON file (``fdtools split --scheme file --file F``).

The file follows ``schemas/split-file-v1.schema.json``::

    version: 1
    name: my-split            # optional: scheme name it is stored under (default "file")
    dataset: beat             # optional: refuse to apply it to another dataset
    splits:
      train: [2_scott_0_9_9, 2_scott_0_10_10]
      val:
        subjects: ["4"]       # every sequence of these subjects
      test:
        sequences: [2_scott_0_65_65@0:30, "2_scott_0_66_66@30:"]  # windows, seconds;
                                                             # quote an open end

YAML is read with a safe loader that keeps names such as ``01`` or ``1_02`` as strings (YAML 1.1
would read them as the integers 1 and 102) and rejects duplicate keys; nothing in the file can run
code.
"""

from __future__ import annotations

import re
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from fdtools._resources import validate_against
from fdtools.errors import FormatError, SplitError
from fdtools.untrusted.documents import parse_json, parse_yaml
from fdtools.formats.base import sha256_file
from fdtools.splits.members import parse_member
from fdtools.splits.registry import SchemeOutcome
from fdtools.splits.rows import natural_key

SCHEMA = "split-file-v1"
MAX_FILE_BYTES = 64 << 20  # a split file lists names; anything larger is not one


@dataclass(frozen=True)
class SplitSpec:
    """One split of a split file: explicit members and/or whole subjects."""

    sequences: tuple[str, ...] = ()
    subjects: tuple[str, ...] = ()


@dataclass(frozen=True)
class SplitFile:
    """A parsed, schema-valid split file."""

    path: str
    sha256: str
    splits: dict[str, SplitSpec]
    name: str | None = None
    dataset: str | None = None
    description: str | None = None


class _StrictSafeLoader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2-like scalars (no 1_000 ints, no yes/no booleans) and no duplicate keys."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_INT, _FLOAT, _BOOL = "tag:yaml.org,2002:int", "tag:yaml.org,2002:float", "tag:yaml.org,2002:bool"
_StrictSafeLoader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag not in (_INT, _FLOAT, _BOOL)]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_StrictSafeLoader.add_implicit_resolver(_INT, re.compile(r"^[-+]?(?:0|[1-9][0-9]*)$"), list("-+0123456789"))
_StrictSafeLoader.add_implicit_resolver(
    _FLOAT,
    re.compile(r"^[-+]?(?:[0-9]+\.[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?$"),
    list("-+.0123456789"),
)
_StrictSafeLoader.add_implicit_resolver(_BOOL, re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF"))
_StrictSafeLoader.add_constructor("tag:yaml.org,2002:map", _StrictSafeLoader.construct_mapping)


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r}")
        out[key] = value
    return out


def read_split_document(path: str | Path) -> Any:
    """Parse a split file (JSON by suffix ``.json``, otherwise YAML) without validating it."""
    path = Path(path)
    if not path.is_file():
        raise SplitError(f"{path}: split file not found")
    if path.stat().st_size > MAX_FILE_BYTES:
        raise SplitError(f"{path}: {path.stat().st_size} bytes is too large for a split file")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise SplitError(f"{path}: cannot read the split file as UTF-8 text ({err})") from None
    try:
        if path.suffix.lower() == ".json":
            return parse_json(text, path, object_pairs_hook=_no_duplicates)
        return parse_yaml(text, path, _StrictSafeLoader)
    except FormatError as err:
        raise SplitError(str(err)) from None


def load_split_file(path: str | Path) -> SplitFile:
    """Read and validate a split file.

    Raises:
        SplitError: the file is missing, not YAML/JSON, or breaks the schema (every violation listed).
    """
    doc = read_split_document(path)
    _check_unquoted_windows(path, doc)
    problems = validate_against(SCHEMA, doc)
    if problems:
        raise SplitError(f"{path}: invalid split file: " + "; ".join(problems))
    splits = {}
    for split, value in doc["splits"].items():
        if isinstance(value, list):
            splits[split] = SplitSpec(sequences=tuple(value))
        else:
            splits[split] = SplitSpec(tuple(value.get("sequences", ())), tuple(value.get("subjects", ())))
    return SplitFile(str(path), sha256_file(path), splits, doc.get("name"), doc.get("dataset"), doc.get("description"))


def _check_unquoted_windows(path: str | Path, doc: Any) -> None:
    """YAML reads an unquoted ``NAME@30:`` list item as the mapping ``{NAME@30: null}``; say so."""
    splits = doc.get("splits") if isinstance(doc, dict) else None
    if not isinstance(splits, dict):
        return
    for split, value in splits.items():
        lists = [value] if isinstance(value, list) else [v for v in value.values() if isinstance(v, list)] if isinstance(value, dict) else []
        for items in lists:
            for item in items:
                if isinstance(item, dict) and len(item) == 1 and None in item.values() and "@" in str(next(iter(item))):
                    window = f"{next(iter(item))}:"
                    raise SplitError(f"{path}: splits/{split}: quote the window '{window}' (in YAML a trailing ':' starts a mapping)")


def resolve_split_file(split_file: SplitFile, table: pd.DataFrame) -> SchemeOutcome:
    """Expand subjects to their sequences and report members the table lacks."""
    names = set(map(str, table["name"]))
    by_subject: dict[str, list[str]] = defaultdict(list)
    durations: dict[str, float] = {}
    for _, row in table.iterrows():
        by_subject[str(row["subject"])].append(str(row["name"]))
        try:
            durations[str(row["name"])] = float(row["frame_count"]) / float(row["fps"])
        except (KeyError, TypeError, ValueError, ZeroDivisionError):
            pass
    splits: dict[str, list[str]] = {}
    missing: dict[str, list[str]] = {}
    problems: list[str] = []
    for split, spec in split_file.splits.items():
        members: list[str] = []
        absent: list[str] = []
        for entry in spec.sequences:
            member = parse_member(entry)
            if member.name not in names:
                absent.append(entry)
                continue
            duration = durations.get(member.name)
            if duration is not None and member.start is not None and member.start >= duration:
                problems.append(f"window {entry!r} starts after the end of its {duration:.2f} s sequence")
                continue
            members.append(str(member))
        for subject in spec.subjects:
            if subject in by_subject:
                members.extend(by_subject[subject])
            else:
                absent.append(f"subject {subject}")
        splits[split] = sorted(dict.fromkeys(members), key=natural_key)
        missing[split] = absent
    notes: dict[str, Any] = {"file": split_file.path, "file_sha256": split_file.sha256}
    if split_file.dataset:
        notes["dataset"] = split_file.dataset
    if split_file.name:
        notes["name"] = split_file.name
    return SchemeOutcome(splits, missing, problems, notes)
