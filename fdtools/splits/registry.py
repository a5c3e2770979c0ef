"""Scheme definitions, the scheme registry and :func:`make_split`, which runs a scheme and checks it.

A scheme is a name, a one-line description, typed parameters and a pure function from a dataset's
sequence table to ``{split: [member, ...]}`` plus a report of the protocol members the table lacks
(:class:`SchemeOutcome`). :func:`make_split` enforces the rules every split obeys (see
:mod:`fdtools.splits.schemes`).
"""

from __future__ import annotations

import math
import warnings
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any, Callable, Literal, Mapping, Sequence

import pandas as pd

from fdtools.errors import FdtoolsDataWarning, SplitError
from fdtools.splits.members import Member, parse_member
from fdtools.splits.rows import iter_rows, natural_sorted, row_subject

DEFAULT_SEED = 0
_MESSAGE_LIMIT = 12  # members listed per split in a warning; the result keeps all of them

ParamKind = Literal["str", "int", "choice", "str_list", "int_list", "float_list"]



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
    default_seed: int = DEFAULT_SEED  # the seed used when none is given (beat-clip: the reference's 42)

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
            seed = self.default_seed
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
        seed = scheme.default_seed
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
        subjects = natural_sorted({row_subject(r) for r in iter_rows(table)})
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
    unassigned = natural_sorted(set(map(str, table["name"])) - used)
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


__all__ = [
    "DEFAULT_SEED",
    "SchemeOutcome",
    "SchemeParameter",
    "SplitResult",
    "SplitScheme",
    "available_schemes",
    "get_scheme",
    "make_split",
    "register_scheme",
]
