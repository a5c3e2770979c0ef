"""Split schemes: the registry behind ``fdtools split --scheme NAME``.

A scheme is a name, a one-line description, typed parameters and a pure function from a dataset's
sequence table (:attr:`fdtools.store.Dataset.table`: one row per sequence with ``name``,
``subject``, ``sentence``, ``labels``, ``frame_count``, ``fps``) to ``{split: [member, ...]}``, plus
a report of the protocol members the table lacks. :func:`make_split` runs a scheme and enforces
the rules every split obeys; :func:`fdtools.splits.split_dataset` also writes it into the store.

Members and windows
-------------------
A member is a sequence name, or a time window of one sequence::

    NAME@START:STOP     seconds from the start of the sequence, e.g. ``2_scott_0_65_65@0:30``
    NAME@START:         from START to the end, e.g. ``2_scott_0_65_65@30:``
    NAME@:STOP          from the start to STOP

The store keeps whole takes, never cut into files; a window selects frames
``[round(START * fps), round(STOP * fps))`` of its sequence and the audio aligned to them (frame i
sits at sample ``i * 16000 / fps``; :func:`member_frame_range`, :func:`member_sample_range`). Only ``beat-official`` (the BEAT README's first/second halves of the
1-hour speakers' emotional takes) and split files produce windows.

Rules (enforced by :func:`make_split`, whatever the scheme)
------------------------------------------------------------
* Members the protocol names but the table lacks are reported exactly (``SplitResult.missing``):
  a :class:`~fdtools.errors.FdtoolsDataWarning` by default, a :class:`~fdtools.errors.SplitError`
  with ``strict=True``.
* An empty split is always a :class:`~fdtools.errors.SplitError`.
* No sequence is in two splits, unless every occurrence is a window and the windows do not overlap.
* Seeded schemes order units by ``sha256(seed, unit name)``: the result depends only on the seed
  and the set of names, not on table order, platform or library versions.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import warnings
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Literal, Mapping, Sequence

import pandas as pd

from fdtools.errors import FdtoolsDataWarning, SplitError
from fdtools.splits import protocols as P

AUDIO_RATE = 16000
DEFAULT_SEED = 0
DEFAULT_RATIOS = (0.8, 0.1, 0.1)
_MESSAGE_LIMIT = 12  # members listed per split in a warning; the result keeps all of them

ParamKind = Literal["str", "int", "choice", "str_list", "int_list", "float_list"]


# --------------------------------------------------------------------------------------------------
# Members and windows


@dataclass(frozen=True)
class Member:
    """A split member: a sequence, or a ``[start, stop)`` window of it in seconds (None = open end)."""

    name: str
    start: float | None = None
    stop: float | None = None

    @property
    def is_window(self) -> bool:
        return self.start is not None or self.stop is not None

    def __str__(self) -> str:
        return format_member(self.name, self.start, self.stop)


_WINDOW_RE = re.compile(r"(?P<start>\d+(?:\.\d+)?)?:(?P<stop>\d+(?:\.\d+)?)?")


def parse_member(entry: str) -> Member:
    """Parse ``NAME`` or ``NAME@START:STOP`` (seconds; either bound may be empty).

    Raises:
        SplitError: the window part is malformed or empty (``START >= STOP``).
    """
    name, sep, window = entry.rpartition("@")
    if not sep:
        return Member(entry)
    match = _WINDOW_RE.fullmatch(window)
    if not name or match is None:
        raise SplitError(f"bad split member {entry!r}: expected NAME or NAME@START:STOP (seconds)")
    start = float(match["start"]) if match["start"] is not None else None
    stop = float(match["stop"]) if match["stop"] is not None else None
    if start is not None and stop is not None and stop <= start:
        raise SplitError(f"bad split member {entry!r}: window stop must be after its start")
    if start == 0.0 and stop is None:
        return Member(name)  # "NAME@0:" is the whole sequence
    return Member(name, start, stop)


def format_member(name: str, start: float | None = None, stop: float | None = None) -> str:
    """Inverse of :func:`parse_member`: ``NAME`` or ``NAME@START:STOP`` with compact numbers."""
    if start is None and stop is None:
        return name
    return f"{name}@{_fmt_seconds(start)}:{_fmt_seconds(stop)}"


def _fmt_seconds(value: float | None) -> str:
    if value is None:
        return ""
    return f"{value:g}" if value == round(value, 6) else repr(value)


def member_frame_range(member: Member | str, fps: float, n_frames: int) -> tuple[int, int]:
    """Frames ``[start, stop)`` of a sequence that a member covers, clipped to ``n_frames``."""
    m = parse_member(member) if isinstance(member, str) else member
    start = 0 if m.start is None else int(round(m.start * fps))
    stop = n_frames if m.stop is None else int(round(m.stop * fps))
    return min(start, n_frames), min(max(stop, start), n_frames)


def member_sample_range(member: Member | str, fps: float, n_frames: int, n_samples: int, rate: int = AUDIO_RATE) -> tuple[int, int]:
    """Audio samples ``[start, stop)`` aligned to the member's frames (frame i <-> sample i * rate / fps).

    A whole sequence covers all ``n_samples``; a window's audio starts at its first frame's sample
    and ends at its end frame's (or the end of the audio for an open end).
    """
    m = parse_member(member) if isinstance(member, str) else member
    f0, f1 = member_frame_range(m, fps, n_frames)
    start = 0 if m.start is None else int(round(f0 * rate / fps))
    stop = n_samples if m.stop is None else int(round(f1 * rate / fps))
    return min(start, n_samples), min(max(stop, start), n_samples)


# --------------------------------------------------------------------------------------------------
# Scheme definitions


@dataclass(frozen=True)
class SchemeParameter:
    """One parameter of a scheme; ``fdtools split --param NAME=VALUE`` sets it (lists: comma-separated)."""

    name: str
    kind: ParamKind
    default: Any
    help: str
    choices: tuple[str, ...] | None = None

    def coerce(self, value: Any) -> Any:
        """Convert a CLI string or a Python value to this parameter's type; SplitError if impossible."""
        try:
            if self.kind.endswith("_list"):
                items = [v.strip() for v in value.split(",")] if isinstance(value, str) else list(value)
                items = [v for v in items if v != ""]
                cast = {"str_list": str, "int_list": int, "float_list": float}[self.kind]
                return [cast(v) for v in items]
            if self.kind == "int":
                return int(value)
            text = str(value)
        except (TypeError, ValueError) as err:
            raise SplitError(f"parameter {self.name!r}: cannot read {value!r} as {self.kind} ({err})") from None
        if self.kind == "choice" and self.choices and text not in self.choices:
            raise SplitError(f"parameter {self.name!r} must be one of {', '.join(self.choices)}, got {text!r}")
        return text


@dataclass(frozen=True)
class SchemeOutcome:
    """What a scheme function returns.

    Attributes:
        splits: split name -> member strings (sequence names or windows).
        missing: split name -> the protocol members absent from the table, exactly.
        problems: other things the user must know (unplaceable takes, empty windows, ...).
        notes: informative extras recorded with the split (e.g. subjects absent from the table).
    """

    splits: dict[str, list[str]]
    missing: dict[str, list[str]] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    notes: dict[str, Any] = field(default_factory=dict)


SchemeFunction = Callable[[pd.DataFrame, dict[str, Any], "int | None"], SchemeOutcome]


@dataclass(frozen=True)
class SplitScheme:
    """A named split recipe: ``function(table, params, seed) -> SchemeOutcome``."""

    name: str
    description: str
    function: SchemeFunction
    parameters: tuple[SchemeParameter, ...] = ()
    seeded: bool = False

    def resolve_params(self, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Defaults updated with ``overrides``, each coerced to its type; unknown names are an error."""
        known = {p.name: p for p in self.parameters}
        overrides = dict(overrides or {})
        unknown = sorted(set(overrides) - set(known))
        if unknown:
            accepted = ", ".join(known) or "none"
            raise SplitError(f"scheme {self.name!r} has no parameter {', '.join(unknown)} (parameters: {accepted})")
        return {n: p.coerce(overrides[n]) if n in overrides else _copy(p.default) for n, p in known.items()}

    def apply(self, table: pd.DataFrame, params: Mapping[str, Any] | None = None, seed: int | None = None) -> SchemeOutcome:
        """Run the scheme function on ``table`` with resolved parameters (no rule checks)."""
        if seed is not None and not self.seeded:
            raise SplitError(f"scheme {self.name!r} is a fixed protocol and takes no seed")
        if self.seeded and seed is None:
            seed = DEFAULT_SEED
        _check_table(table)
        return self.function(table, self.resolve_params(params), seed)


def _copy(value: Any) -> Any:
    return list(value) if isinstance(value, (list, tuple)) else value


_REGISTRY: dict[str, SplitScheme] = {}


def register_scheme(scheme: SplitScheme) -> SplitScheme:
    """Add ``scheme`` to the registry (a name can be registered once)."""
    if scheme.name in _REGISTRY:
        raise ValueError(f"split scheme {scheme.name!r} is already registered")
    _REGISTRY[scheme.name] = scheme
    return scheme


def available_schemes() -> list[SplitScheme]:
    """Every registered scheme, in registration order."""
    return list(_REGISTRY.values())


def get_scheme(name: str) -> SplitScheme:
    """The scheme called ``name``; SplitError naming the known schemes otherwise."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise SplitError(f"unknown split scheme {name!r}; known: {', '.join(_REGISTRY)}") from None


# --------------------------------------------------------------------------------------------------
# Running a scheme


@dataclass
class SplitResult:
    """A checked split, ready for :meth:`fdtools.store.Dataset.write_split`."""

    scheme: str
    splits: dict[str, list[str]]
    params: dict[str, Any]
    seed: int | None
    missing: dict[str, list[str]] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    unassigned: list[str] = field(default_factory=list)
    notes: dict[str, Any] = field(default_factory=dict)

    def counts(self) -> dict[str, int]:
        return {k: len(v) for k, v in self.splits.items()}

    def record(self) -> dict[str, Any]:
        """The JSON-safe ``params`` document stored with the split (scheme, parameters, report)."""
        doc: dict[str, Any] = {"scheme": self.scheme, "parameters": _jsonable(self.params)}
        doc["missing"] = {k: len(v) for k, v in self.missing.items() if v}
        doc["unassigned"] = len(self.unassigned)
        if self.problems:
            doc["problems"] = list(self.problems)
        if self.notes:
            doc["notes"] = _jsonable(self.notes)
        return doc


def make_split(
    table: pd.DataFrame,
    scheme: SplitScheme | str,
    *,
    params: Mapping[str, Any] | None = None,
    seed: int | None = None,
    strict: bool = False,
    dataset: str | None = None,
) -> SplitResult:
    """Apply ``scheme`` to a sequence table and check the result.

    Args:
        table: one row per sequence (``Dataset.table``).
        scheme: a registered scheme or its name.
        params: parameter overrides (see ``SplitScheme.parameters``).
        seed: for seeded schemes (default :data:`DEFAULT_SEED`); fixed protocols take none.
        strict: raise instead of warning when protocol members are missing (or the scheme reports
            another problem, e.g. an empty half of a BEAT take).
        dataset: the dataset's name, for messages (and the split file's ``dataset`` check).

    Returns:
        The checked :class:`SplitResult`.

    Raises:
        SplitError: bad parameters, missing members under ``strict``, an empty split, or a sequence
            in two splits.
    """
    scheme = get_scheme(scheme) if isinstance(scheme, str) else scheme
    label = f"scheme {scheme.name!r}" + (f" on dataset {dataset!r}" if dataset else "")
    if seed is None and scheme.seeded:
        seed = DEFAULT_SEED
    resolved = scheme.resolve_params(params)
    outcome = scheme.apply(table, resolved, seed)
    expected = outcome.notes.get("dataset")
    if expected and dataset and expected != dataset:
        raise SplitError(f"{label}: the split is for dataset {expected!r}")

    splits = {k: list(v) for k, v in outcome.splits.items()}
    missing = {k: list(v) for k, v in outcome.missing.items() if v}
    _check_members(table, splits, label)
    absent = [str(a) for a in outcome.notes.get("absent_subjects", [])]
    if not any(splits.values()):
        subjects = _sorted({_subject(r) for r in _rows(table)})
        raise SplitError(
            f"{label}: no sequence of the dataset belongs to this protocol (is it the right dataset? its subjects: "
            f"{_shorten(subjects)})"
        )
    messages = _missing_messages(missing, splits, absent) + list(outcome.problems)
    if absent:
        messages.insert(0, f"subjects absent from the dataset: {_shorten(absent)}")
    if missing or outcome.problems:
        text = f"{label}: " + "; ".join(messages)
        if strict:
            raise SplitError(text + " (--strict)")
        warnings.warn(text, FdtoolsDataWarning, stacklevel=2)
    empty = [k for k, v in splits.items() if not v]
    if empty:
        details = []
        for split in empty:
            n = len(missing.get(split, []))
            details.append(f"{split!r} is empty" + (f": none of its {n} members is in the dataset" if n else ""))
        raise SplitError(f"{label}: split " + "; ".join(details))

    used = {parse_member(m).name for members in splits.values() for m in members}
    unassigned = _sorted(set(map(str, table["name"])) - used)
    return SplitResult(scheme.name, splits, resolved, seed, missing, list(outcome.problems), unassigned, dict(outcome.notes))


def _shorten(items: Sequence[str], limit: int = _MESSAGE_LIMIT) -> str:
    more = f" and {len(items) - limit} more" if len(items) > limit else ""
    return ", ".join(items[:limit]) + more


def _missing_messages(missing: dict[str, list[str]], splits: dict[str, list[str]], absent: Sequence[str]) -> list[str]:
    """One line per split; members of wholly absent subjects are counted, not listed (they are in
    ``SplitResult.missing``)."""
    prefixes = tuple(f"{a.split(' (')[0]}{sep}" for a in absent for sep in ("_", " "))
    out = []
    for split, labels in missing.items():
        total = len(labels) + len(splits.get(split, []))
        listed = [m for m in labels if not m.startswith(prefixes)] if prefixes else labels
        text = f"{len(labels)} of {total} {split} members missing"
        if len(listed) < len(labels):
            text += f" ({len(labels) - len(listed)} of absent subjects)"
        out.append(text + (f": {_shorten(listed)}" if listed else ""))
    return out


def _check_members(table: pd.DataFrame, splits: dict[str, list[str]], label: str) -> None:
    """Names exist; no duplicates; a sequence in several places only as disjoint windows."""
    names = set(map(str, table["name"]))
    places: dict[str, list[tuple[str, Member]]] = defaultdict(list)
    for split, members in splits.items():
        if len(set(members)) != len(members):
            dup = sorted({m for m in members if members.count(m) > 1})
            raise SplitError(f"{label}: split {split!r} lists {', '.join(dup[:5])} more than once")
        for entry in members:
            member = parse_member(entry)
            if member.name not in names:
                raise SplitError(f"{label}: split {split!r} names unknown sequence {member.name!r}")
            places[member.name].append((split, member))
    for name, where in places.items():
        if len(where) < 2:
            continue
        if not all(m.is_window for _, m in where):
            splits_named = sorted({s for s, _ in where})
            if len(splits_named) == 1:
                raise SplitError(f"{label}: split {splits_named[0]!r} lists sequence {name!r} both whole and as a window")
            raise SplitError(f"{label}: sequence {name!r} is in {' and '.join(splits_named)} (leakage)")
        spans = sorted(((m.start or 0.0), (math.inf if m.stop is None else m.stop), s) for s, m in where)
        for (a0, a1, sa), (b0, _b1, sb) in zip(spans, spans[1:]):
            if b0 < a1:
                raise SplitError(f"{label}: windows of {name!r} in {sa} and {sb} overlap (leakage)")


def _check_table(table: pd.DataFrame) -> None:
    if "name" not in table.columns or "subject" not in table.columns:
        raise SplitError(f"sequence table lacks column(s) 'name'/'subject' (has {', '.join(map(str, table.columns))})")
    if table["name"].duplicated().any():
        dup = table.loc[table["name"].duplicated(), "name"].tolist()
        raise SplitError(f"sequence table has duplicate names: {', '.join(map(str, dup[:5]))}")


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set)):
        return [_jsonable(v) for v in value]
    if hasattr(value, "item"):  # numpy scalar
        return value.item()
    return value


# --------------------------------------------------------------------------------------------------
# Row parsing: labels first, then the sequence name (readers differ; names follow the sources)


def _labels(row: Any) -> dict[str, Any]:
    value = row.get("labels") if hasattr(row, "get") else None
    if isinstance(value, Mapping):
        return dict(value)
    if isinstance(value, str) and value.strip().startswith("{"):
        try:
            parsed = json.loads(value)
        except ValueError:
            return {}
        return parsed if isinstance(parsed, dict) else {}
    return {}


def _text(value: Any) -> str | None:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    text = str(value).strip()
    return text or None


def _subject(row: Any) -> str:
    subject = _text(row.get("subject"))
    if subject:
        return subject
    name = str(row["name"])
    return name.rsplit("_", 1)[0] if "_" in name else name


def _rows(table: pd.DataFrame) -> Iterable[Any]:
    for _, row in table.iterrows():
        yield row


def _duration(row: Any) -> float | None:
    count, fps = row.get("frame_count"), row.get("fps")
    try:
        count, fps = float(count), float(fps)
    except (TypeError, ValueError):
        return None
    if not (math.isfinite(count) and math.isfinite(fps)) or fps <= 0:
        return None
    return count / fps


_DIGITS = re.compile(r"(\d+)")


def natural_key(name: str) -> tuple[Any, ...]:
    """Sort key that orders ``x_9`` before ``x_10`` (members are listed in this order)."""
    return tuple(int(part) if i % 2 else part for i, part in enumerate(_DIGITS.split(name)))


def _sorted(names: Iterable[str]) -> list[str]:
    return sorted(names, key=natural_key)


def _assign(keys: Mapping[str, Any], expected: Mapping[str, Sequence[tuple[Any, str]]]) -> tuple[dict[str, list[str]], dict[str, list[str]]]:
    """Map protocol keys to sequence names: splits (sorted names) and missing member labels."""
    by_key: dict[Any, list[str]] = defaultdict(list)
    for name, key in keys.items():
        if key is not None:
            by_key[key].append(name)
    splits: dict[str, list[str]] = {}
    missing: dict[str, list[str]] = {}
    for split, members in expected.items():
        found: list[str] = []
        absent: list[str] = []
        for key, label in members:
            names = by_key.get(key)
            if names:
                found.extend(names)
            else:
                absent.append(label)
        splits[split] = _sorted(found)
        missing[split] = absent
    return splits, missing


def _absent(expected_subjects: Iterable[str], present: Iterable[str]) -> list[str]:
    have = set(present)
    return [s for s in dict.fromkeys(expected_subjects) if s not in have]


# --- BIWI -----------------------------------------------------------------------------------------

_BIWI_TOKEN = re.compile(r"(?P<e>[eE]?)(?P<n>\d{1,2})")


def biwi_sentence(row: Any) -> tuple[bool, int] | None:
    """(emotional, index 1..40) of a BIWI row: labels, else the sentence token or the name's last token.

    ``e01``..``e40`` are emotional and ``01``..``40`` neutral; a bare 41..80 is FaceXHuBERT's numbering
    of the emotional sentences (index + 40).
    """
    labels = _labels(row)
    if isinstance(labels.get("emotional"), bool) and labels.get("sentence_index") is not None:
        try:
            return labels["emotional"], int(labels["sentence_index"])
        except (TypeError, ValueError):
            pass
    for token in (_text(labels.get("sentence_token")), _text(row.get("sentence")), str(row["name"]).rsplit("_", 1)[-1]):
        match = _BIWI_TOKEN.fullmatch(token or "")
        if match is None:
            continue
        n = int(match["n"])
        if match["e"]:
            return (True, n) if 1 <= n <= 40 else None
        if 1 <= n <= 40:
            return False, n
        if 41 <= n <= 80:
            return True, n - 40
    return None


def _biwi_label(subject: str, emotional: bool, index: int) -> str:
    return f"{subject}_{'e' if emotional else ''}{index:02d}"


def _biwi_keys(table: pd.DataFrame) -> dict[str, tuple[str, bool, int] | None]:
    keys: dict[str, tuple[str, bool, int] | None] = {}
    for row in _rows(table):
        sentence = biwi_sentence(row)
        keys[str(row["name"])] = (_subject(row), *sentence) if sentence else None
    return keys


def _scheme_biwi(table: pd.DataFrame, params: dict[str, Any], seed: int | None) -> SchemeOutcome:
    seen, unseen = params["seen_subjects"], params["unseen_subjects"]
    if set(seen) & set(unseen):
        raise SplitError(f"scheme 'biwi': subjects {sorted(set(seen) & set(unseen))} are both seen and unseen")
    expected: dict[str, list[tuple[Any, str]]] = {}
    for split, (first, last) in P.BIWI_SENTENCE_RANGES.items():
        subjects = unseen if split == "test_b" else seen
        expected[split] = [((s, True, i), _biwi_label(s, True, i)) for s in subjects for i in range(first, last + 1)]
    keys = _biwi_keys(table)
    splits, missing = _assign(keys, expected)
    present = {k[0] for k in keys.values() if k}
    notes = {"absent_subjects": _absent([*seen, *unseen], present)} if _absent([*seen, *unseen], present) else {}
    return SchemeOutcome(splits, missing, notes=notes)


def _scheme_biwi_facexhubert(table: pd.DataFrame, params: dict[str, Any], seed: int | None) -> SchemeOutcome:
    subjects = params["subjects"]
    expected = {
        split: [((s, e, i), _biwi_label(s, e, i)) for s in subjects for e in (False, True) for i in range(first, last + 1)]
        for split, (first, last) in P.FACEXHUBERT_SENTENCE_RANGES.items()
    }
    keys = _biwi_keys(table)
    splits, missing = _assign(keys, expected)
    absent = _absent(subjects, {k[0] for k in keys.values() if k})
    return SchemeOutcome(splits, missing, notes={"absent_subjects": absent} if absent else {})


# --- VOCASET --------------------------------------------------------------------------------------

_TRAILING_INT = re.compile(r"(\d+)$")


def vocaset_sentence(row: Any) -> int | None:
    """Sentence number of a VOCASET row (``sentence01`` -> 1): labels, sentence column, then name."""
    labels = _labels(row)
    if labels.get("sentence_index") is not None:
        try:
            return int(labels["sentence_index"])
        except (TypeError, ValueError):
            pass
    for token in (_text(row.get("sentence")), str(row["name"]).rsplit("_", 1)[-1]):
        match = _TRAILING_INT.search(token or "")
        if match:
            return int(match[1])
    return None


def _scheme_vocaset(table: pd.DataFrame, params: dict[str, Any], seed: int | None) -> SchemeOutcome:
    groups = {"train": params["train_subjects"], "val": params["val_subjects"], "test": params["test_subjects"]}
    flat = [s for g in groups.values() for s in g]
    if len(set(flat)) != len(flat):
        raise SplitError("scheme 'vocaset': a subject is listed in two splits")
    expected = {
        split: [((s, i), f"{s}_sentence{i:02d}") for s in groups[split] for i in range(first, last + 1)]
        for split, (first, last) in P.VOCASET_SENTENCE_RANGES.items()
    }
    keys: dict[str, Any] = {}
    for row in _rows(table):
        index = vocaset_sentence(row)
        keys[str(row["name"])] = (_subject(row), index) if index is not None else None
    splits, missing = _assign(keys, expected)
    absent = _absent(flat, {k[0] for k in keys.values() if k})
    return SchemeOutcome(splits, missing, notes={"absent_subjects": absent} if absent else {})


# --- Multiface ------------------------------------------------------------------------------------

_MULTIFACE_FOLDER = re.compile(r"m--\d+--\d+--(?P<entity>[^-]+)--")
_MULTIFACE_SENTENCE_ID = {s.lower(): i + 1 for i, s in enumerate(P.MULTIFACE_SENTENCES)}


def _entity_key(entity: str) -> str:
    return entity.lstrip("0") or "0"  # "002645310" and "2645310" name the same entity


def multiface_entity(row: Any) -> str:
    """Entity id of a Multiface row: labels ``entity``, the subject (bare or capture folder), the name."""
    labels = _labels(row)
    for text in (_text(labels.get("entity")), _text(row.get("subject"))):
        if text:
            match = _MULTIFACE_FOLDER.search(text)
            return match["entity"] if match else text
    name = str(row["name"])
    return name.split("_SEN_", 1)[0] if "_SEN_" in name else name.split("_", 1)[0]


def multiface_sentence_id(row: Any) -> int | None:
    """FaceDiffuser sentence id (1..50) of a Multiface row; None for segments that are not sentences."""
    labels = _labels(row)
    for text in (_text(labels.get("sentence")), _text(row.get("sentence")), str(row["name"])):
        if not text:
            continue
        at = text.find("SEN_")
        if at >= 0 and (sid := _MULTIFACE_SENTENCE_ID.get(text[at:].lower())) is not None:
            return sid
    return None


def _scheme_multiface(table: pd.DataFrame, params: dict[str, Any], seed: int | None) -> SchemeOutcome:
    order = params["entity_order"]
    if len(order) != len(P.MULTIFACE_ENTITIES) or len({_entity_key(e) for e in order}) != len(order):
        raise SplitError(f"scheme 'multiface': entity_order must list {len(P.MULTIFACE_ENTITIES)} distinct entities (FaceDiffuser ids 1..13), got {len(order)}")
    by_id = {i + 1: e for i, e in enumerate(order)}
    groups = {"train": P.MULTIFACE_SEEN_IDS, "val": P.MULTIFACE_SEEN_IDS, "test_a": P.MULTIFACE_SEEN_IDS, "test_b": P.MULTIFACE_UNSEEN_IDS}
    expected = {
        split: [
            ((_entity_key(by_id[i]), sid), f"{by_id[i]}_{P.MULTIFACE_SENTENCES[sid - 1]}")
            for i in groups[split]
            for sid in range(first, last + 1)
        ]
        for split, (first, last) in P.MULTIFACE_SENTENCE_RANGES.items()
    }
    keys: dict[str, Any] = {}
    for row in _rows(table):
        sid = multiface_sentence_id(row)
        keys[str(row["name"])] = (_entity_key(multiface_entity(row)), sid) if sid is not None else None
    splits, missing = _assign(keys, expected)
    present = {k[0] for k in keys.values() if k}
    absent = [f"{e} (id {i})" for i, e in by_id.items() if _entity_key(e) not in present]
    notes: dict[str, Any] = {"subject_ids": {str(i): e for i, e in by_id.items()}, "subject_ids_verified": False}
    if absent:
        notes["absent_subjects"] = absent
    return SchemeOutcome(splits, missing, notes=notes)


# --- BEAT -----------------------------------------------------------------------------------------

_BEAT_STEM = re.compile(r"(?P<spk>\d+)_(?P<who>[^_]+)_(?P<type>\d+)_(?P<start>\d+)_(?P<end>\d+)")


@dataclass(frozen=True)
class BeatTake:
    """What a BEAT take name ``<speaker>_<name>_<type>_<start>_<end>`` says."""

    speaker: int
    type: int
    start: int
    end: int


def beat_take(row: Any) -> BeatTake | None:
    """Speaker id, type and id range of a BEAT row: labels first, then the take stem in the name."""
    labels = _labels(row)
    # the fdtools BEAT reader stores the numeric type as "type_token" ("type" is "speech"/"conversation")
    type_value = labels.get("type_token", labels.get("type"))
    try:
        take = BeatTake(int(labels["speaker_id"]), int(type_value), int(labels["take_start"]), int(labels["take_end"]))
    except (KeyError, TypeError, ValueError):
        match = _BEAT_STEM.search(str(row["name"]))
        if match is None:
            return None
        take = BeatTake(int(match["spk"]), int(match["type"]), int(match["start"]), int(match["end"]))
    return take if take.start <= take.end else None


def beat_emotion(row: Any) -> str:
    """Emotion of a take: labels ``emotion``, else the README id ranges; "mixed" if a take spans two."""
    labels = _labels(row)
    if _text(labels.get("emotion")):
        return str(labels["emotion"])
    take = beat_take(row)
    if take is None:
        return "unknown"
    first, last = P.beat_emotion_for_id(take.type, take.start), P.beat_emotion_for_id(take.type, take.end)
    if first is None or last is None:
        return "unknown"
    return first if first == last else "mixed"


def _beat_plan(speaker: int) -> dict[tuple[int, int], str]:
    """(type, id) -> split, or "half" for the 1-hour speakers' halved takes."""
    four_hour = speaker in P.BEAT_FOUR_HOUR_SPEAKERS
    table = P.BEAT_FOUR_HOUR_SPLIT if four_hour else P.BEAT_ONE_HOUR_SPLIT
    plan = {(t, i): split for split, per_type in table.items() for t, ids in per_type.items() for i in ids}
    for t, ids in P.BEAT_EXTRA_TRAIN.get(speaker, {}).items():
        plan.update({(t, i): "train" for i in ids})
    if not four_hour:
        plan.update({(t, i): "half" for t, ids in P.BEAT_ONE_HOUR_HALVED.items() for i in ids})
    return plan


def _scheme_beat_official(table: pd.DataFrame, params: dict[str, Any], seed: int | None) -> SchemeOutcome:
    speakers = params["speakers"] or [*P.BEAT_FOUR_HOUR_SPEAKERS, *P.BEAT_ONE_HOUR_SPEAKERS]
    unknown = sorted(set(speakers) - set(P.BEAT_FOUR_HOUR_SPEAKERS) - set(P.BEAT_ONE_HOUR_SPEAKERS))
    if unknown:
        raise SplitError(f"scheme 'beat-official': the official split has no speaker {unknown} (speakers are 1..30)")
    splits: dict[str, list[str]] = {"train": [], "val": [], "test": []}
    problems: list[str] = []
    covered: set[tuple[int, int, int]] = set()
    halves_placed: set[tuple[int, int, int, str]] = set()
    plans = {s: _beat_plan(s) for s in speakers}
    for row in _rows(table):
        take = beat_take(row)
        if take is None or take.speaker not in plans:
            continue
        name, plan = str(row["name"]), plans[take.speaker]
        ids = range(take.start, take.end + 1)
        places = {plan.get((take.type, i)) for i in ids}
        if places == {None}:
            continue  # a type or id the English split does not use
        covered.update((take.speaker, take.type, i) for i in ids)
        if len(places) > 1:
            problems.append(f"take {name!r} spans ids that the split puts in {' and '.join(sorted(map(str, places - {None})))}; left out")
            continue
        place = places.pop()
        if place != "half":
            splits[place].append(name)
            continue
        if take.start != take.end:
            problems.append(f"take {name!r} covers several ids but is one of the halved takes; left out")
            continue
        cut = P.BEAT_HALF_CUT_SECONDS[take.type % 2]
        duration = _duration(row)
        splits[P.BEAT_HALF_SPLITS["a"]].append(format_member(name, None, cut))
        halves_placed.add((take.speaker, take.type, take.start, "a"))
        if duration is not None and duration <= cut:
            problems.append(f"take {name!r} is {duration:.1f} s long, so its second half (after {cut:g} s) is empty")
            continue
        splits[P.BEAT_HALF_SPLITS["b"]].append(format_member(name, cut, None))
        halves_placed.add((take.speaker, take.type, take.start, "b"))

    missing: dict[str, list[str]] = {"train": [], "val": [], "test": []}
    for speaker, plan in plans.items():
        for (t, i), place in sorted(plan.items()):
            label = f"speaker {speaker} {'S' if t % 2 == 0 else 'C'} {i}"
            if place != "half":
                if (speaker, t, i) not in covered:
                    missing[place].append(label)
                continue
            for half, split in P.BEAT_HALF_SPLITS.items():
                if (speaker, t, i, half) not in halves_placed:
                    missing[split].append(f"{label} ({'first' if half == 'a' else 'second'} half)")
    present = {take.speaker for take in map(beat_take, _rows(table)) if take is not None}
    absent = [s for s in speakers if s not in present]
    notes = {"absent_subjects": [f"speaker {s}" for s in absent]} if absent else {}
    return SchemeOutcome({k: _sorted(v) for k, v in splits.items()}, missing, problems, notes)


# --- Seeded schemes -------------------------------------------------------------------------------


def split_names(ratios: Sequence[float]) -> list[str]:
    """Split names for 2 ratios (train, test) or 3 (train, val, test)."""
    if len(ratios) == 3:
        return ["train", "val", "test"]
    if len(ratios) == 2:
        return ["train", "test"]
    raise SplitError(f"--ratios takes 2 (train,test) or 3 (train,val,test) values, got {len(ratios)}")


def _check_ratios(ratios: Sequence[float]) -> dict[str, float]:
    names = split_names(ratios)
    if any(not math.isfinite(r) or r < 0 for r in ratios):
        raise SplitError(f"ratios must be non-negative numbers, got {list(ratios)}")
    if abs(sum(ratios) - 1.0) > 1e-6:
        raise SplitError(f"ratios must sum to 1, got {list(ratios)} (sum {sum(ratios):g})")
    return {n: float(r) for n, r in zip(names, ratios) if r > 0}


def allocate_counts(n: int, ratios: Mapping[str, float]) -> dict[str, int]:
    """Split ``n`` units by ``ratios`` (largest remainder), giving every split at least one unit.

    Raises:
        SplitError: fewer units than splits.
    """
    names = list(ratios)
    if n < len(names):
        raise SplitError(f"{n} unit(s) cannot fill {len(names)} splits ({', '.join(names)})")
    exact = {k: n * ratios[k] for k in names}
    counts = {k: math.floor(v) for k, v in exact.items()}
    for k in sorted(names, key=lambda k: (-(exact[k] - counts[k]), names.index(k)))[: n - sum(counts.values())]:
        counts[k] += 1
    for k in names:
        if counts[k] == 0:  # take one unit from the largest split
            donor = max(names, key=lambda d: (counts[d], -names.index(d)))
            counts[donor] -= 1
            counts[k] += 1
    return counts


def _seeded_order(items: Iterable[str], seed: int, salt: str = "") -> list[str]:
    """A seeded permutation that depends only on the seed and the names (stable across versions)."""
    def key(item: str) -> str:
        return hashlib.sha256(f"{seed}\x00{salt}\x00{item}".encode()).hexdigest()

    return sorted(dict.fromkeys(items), key=lambda item: (key(item), item))


def _units(table: pd.DataFrame, by: str) -> dict[str, list[str]]:
    """Unit -> sequence names. The store keeps each take whole as one sequence, so a take unit is
    its sequence (readers' ``take`` labels are ids within a speaker or session, not unique keys)."""
    units: dict[str, list[str]] = defaultdict(list)
    for row in _rows(table):
        name = str(row["name"])
        units[_subject(row) if by == "subject" else name].append(name)
    return dict(units)


def _scheme_random(table: pd.DataFrame, params: dict[str, Any], seed: int | None) -> SchemeOutcome:
    ratios = _check_ratios(params["ratios"])
    units = _units(table, params["by"])
    counts = allocate_counts(len(units), ratios)
    order = _seeded_order(units, seed if seed is not None else DEFAULT_SEED, "random")
    splits: dict[str, list[str]] = {}
    at = 0
    for split, count in counts.items():
        splits[split] = _sorted(n for unit in order[at : at + count] for n in units[unit])
        at += count
    return SchemeOutcome(splits, notes={"units": params["by"], "unit_counts": counts})


def _scheme_beat_take(table: pd.DataFrame, params: dict[str, Any], seed: int | None) -> SchemeOutcome:
    seed = DEFAULT_SEED if seed is None else seed
    ratios = _check_ratios(params["ratios"])
    speakers, types = set(params["speakers"]), set(params["types"])
    strata: dict[tuple[str, str], list[str]] = defaultdict(list)
    for row in _rows(table):
        take_name, info = str(row["name"]), beat_take(row)
        if speakers and (info is None or info.speaker not in speakers):
            continue
        if types and (info is None or info.type not in types):
            continue
        subject = str(info.speaker) if info is not None else _subject(row)
        strata[(subject, beat_emotion(row))].append(take_name)
    total = sum(len(v) for v in strata.values())
    if total == 0:
        raise SplitError(f"scheme 'beat-take': no take matches speakers={sorted(speakers) or 'all'} types={sorted(types) or 'all'}")
    targets = allocate_counts(total, ratios)
    alloc = _stratified_allocation({k: len(v) for k, v in strata.items()}, targets, seed)
    splits: dict[str, list[str]] = {k: [] for k in targets}
    for stratum, members in sorted(strata.items()):
        order = _seeded_order(members, seed, f"beat-take/{stratum[0]}/{stratum[1]}")
        at = 0
        for split in targets:
            chosen = order[at : at + alloc[stratum][split]]
            splits[split].extend(chosen)
            at += alloc[stratum][split]
    strata_report = {f"{s}/{e}": len(v) for (s, e), v in sorted(strata.items())}
    return SchemeOutcome({k: _sorted(v) for k, v in splits.items()}, notes={"strata": strata_report})


def _stratified_allocation(sizes: Mapping[Any, int], targets: Mapping[str, int], seed: int) -> dict[Any, dict[str, int]]:
    """Integer counts per (stratum, split): row sums = stratum sizes, column sums = split targets.

    Starts from the floor of the proportional share and hands out the remaining units by largest
    fractional part (ties in a seeded order), so each cell is within one of its exact share when
    possible.
    """
    total = sum(sizes.values())
    keys = sorted(sizes)
    exact = {(k, s): sizes[k] * targets[s] / total for k in keys for s in targets}
    alloc = {cell: math.floor(v) for cell, v in exact.items()}
    row_left = {k: sizes[k] - sum(alloc[(k, s)] for s in targets) for k in keys}
    col_left = {s: targets[s] - sum(alloc[(k, s)] for k in keys) for s in targets}
    tie = {c: i for i, c in enumerate(_seeded_order([f"{k}|{s}" for k, s in exact], seed, "tie"))}
    for k, s in sorted(exact, key=lambda c: (-(exact[c] - alloc[c]), tie[f"{c[0]}|{c[1]}"])):
        if row_left[k] > 0 and col_left[s] > 0:
            alloc[(k, s)] += 1
            row_left[k] -= 1
            col_left[s] -= 1
    for k in keys:  # rare leftovers: any cell with room in both its row and column
        for s in targets:
            while row_left[k] > 0 and col_left[s] > 0:
                alloc[(k, s)] += 1
                row_left[k] -= 1
                col_left[s] -= 1
    return {k: {s: alloc[(k, s)] for s in targets} for k in keys}


# --- Split files ----------------------------------------------------------------------------------


def _scheme_file(table: pd.DataFrame, params: dict[str, Any], seed: int | None) -> SchemeOutcome:
    from fdtools.splits.split_file import load_split_file, resolve_split_file

    if not params["path"]:
        raise SplitError("scheme 'file' needs a split file (--file F)")
    return resolve_split_file(load_split_file(params["path"]), table)


# --------------------------------------------------------------------------------------------------
# The registry

_RATIOS = SchemeParameter("ratios", "float_list", list(DEFAULT_RATIOS), "train,val,test fractions (or train,test), summing to 1")

register_scheme(SplitScheme(
    "biwi",
    "BIWI FaceFormer/CodeTalker/FaceDiffuser protocol, emotional sentences: train/val/test_a (6 seen subjects), test_b (8 unseen) = 192/24/24/32",
    _scheme_biwi,
    (
        SchemeParameter("seen_subjects", "str_list", list(P.BIWI_SEEN_SUBJECTS), "training subjects (train, val, test_a)"),
        SchemeParameter("unseen_subjects", "str_list", list(P.BIWI_UNSEEN_SUBJECTS), "unseen subjects (test_b)"),
    ),
))  # fmt: skip
register_scheme(SplitScheme(
    "biwi-facexhubert",
    "BIWI FaceXHuBERT split: all 14 subjects, neutral + emotional; sentences 1-36 / 37-38 / 39-40 of each = 1008/56/56",
    _scheme_biwi_facexhubert,
    (SchemeParameter("subjects", "str_list", list(P.BIWI_SUBJECTS), "subjects (each appears in every split)"),),
))  # fmt: skip
register_scheme(SplitScheme(
    "vocaset",
    "VOCASET voca/FaceFormer split: 8/2/2 subjects with sentences 1-40 / 21-40 / 21-40 = 320/40/40",
    _scheme_vocaset,
    (
        SchemeParameter("train_subjects", "str_list", list(P.VOCASET_TRAIN_SUBJECTS), "train subjects"),
        SchemeParameter("val_subjects", "str_list", list(P.VOCASET_VAL_SUBJECTS), "val subjects"),
        SchemeParameter("test_subjects", "str_list", list(P.VOCASET_TEST_SUBJECTS), "test subjects"),
    ),
))  # fmt: skip
register_scheme(SplitScheme(
    "multiface",
    "Multiface FaceDiffuser split: 9 seen subjects x sentences 1-40 / 41-45 / 46-50, 4 unseen x 46-50 = 360/45/45/20",
    _scheme_multiface,
    (
        SchemeParameter(
            "entity_order", "str_list", list(P.MULTIFACE_ENTITIES),
            "entities for FaceDiffuser subject ids 1..13, in order (default: multiface download_config.json order; the real mapping is UNVERIFIED)",
        ),
    ),
))  # fmt: skip
register_scheme(SplitScheme(
    "beat-official",
    "BEAT README English train/val/test lists by speaker and take id; 1-hour speakers' halved takes as windows (NAME@0:30, NAME@30:)",
    _scheme_beat_official,
    (SchemeParameter("speakers", "int_list", [], "speaker ids to include (default: all 30; e.g. 2,4,6,8 for BEAT-16h)"),),
))  # fmt: skip
register_scheme(SplitScheme(
    "beat-take",
    "BEAT seeded split at take level, stratified by speaker and emotion (no clip leakage)",
    _scheme_beat_take,
    (
        _RATIOS,
        SchemeParameter("speakers", "int_list", [], "speaker ids to include (default: all; FaceDiffuser used 2,4,6,8)"),
        SchemeParameter("types", "int_list", [], "take types to include (default: all; 0 = English speech)"),
    ),
    seeded=True,
))  # fmt: skip
register_scheme(SplitScheme(
    "random",
    "Seeded random split by subject, sequence or take (--by), with --ratios",
    _scheme_random,
    (_RATIOS, SchemeParameter("by", "choice", "subject", "unit kept whole in one split", ("subject", "sequence", "take"))),
    seeded=True,
))  # fmt: skip
register_scheme(SplitScheme(
    "file",
    "Custom split from a YAML/JSON file (schemas/split-file-v1.schema.json), given with --file",
    _scheme_file,
    (SchemeParameter("path", "str", "", "the split file"),),
))  # fmt: skip
