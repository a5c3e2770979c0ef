"""The retarget map file (format ``fdtools-retarget-map`` v1 and v2, YAML or JSON): model, loading, checking.

A map turns frames of a *source* channel list into frames of a *target* channel list::

    format: fdtools-retarget-map
    version: 2                             # 1 is read too: a v1 map is a v2 map without combine
    name: arkit52-to-vrm1
    source: {name_set: arkit52}            # a built-in name set, or channels: [explicit list]
    target: {name: vrm1, channels: [happy, aa, blink, ...]}
    defaults: {gain: 1.0, offset: 0.0, clamp: [0.0, 1.0]}      # optional
    mappings:
      - target: aa
        sources: [jawOpen]                 # a name means weight 1
      - target: blink
        sources: [{channel: eyeBlinkLeft, weight: 0.5}, {channel: eyeBlinkRight, weight: 0.5}]
        gain: 1.2
        clamp: [0, 1]                      # null: no clamp
        curve: [[0, 0], [0.3, 0.1], [1, 1]]
      - target: mouthFunnel
        sources: [mouth_funnel_dl, mouth_funnel_dr]
        combine: max                       # version 2: sum (default) | max | min

Each target channel is evaluated as ``y = offset + gain * combine(weight_i * x_i)``, where ``combine``
is ``sum`` (the weighted sum, version 1's only rule), ``max`` or ``min``, then passed through
the optional piecewise-linear ``curve`` (points ``[x, y]`` with increasing ``x``; constant beyond the
ends), then clamped to ``clamp = [lo, hi]``. A mapping with no sources is the constant ``offset``
(passed through curve and clamp). The JSON Schemas are ``schemas/retarget-map-v1.schema.json`` and
``schemas/retarget-map-v2.schema.json``; a map is written as version 1 when no mapping needs
``combine`` (so v1 maps, and their digests, stay as they were), else as version 2.

:func:`check_map_document` reports *every* problem at once (schema violations, unknown name sets,
unknown or repeated source names, targets without a mapping, mappings of unknown targets, repeated
targets, bad clamp ranges and curves, a map whose every target is a constant); fewer than half of
the targets mapped is a warning naming the unmapped ones. :func:`load_map` raises :class:`RetargetMapError` listing them.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fdtools._resources import validate_against
from fdtools.errors import ConfigError, FormatError
from fdtools.untrusted.documents import parse_json, parse_yaml
from fdtools.retarget.matching import suggest
from fdtools.retarget.namesets import get_name_set, is_name_set

FORMAT_NAME = "fdtools-retarget-map"
FORMAT_VERSIONS = (1, 2)
COMBINE_RULES = ("sum", "max", "min")
BUNDLED_DIR = Path(__file__).resolve().parent / "maps"


class RetargetMapError(ConfigError):
    """A retarget map is invalid; ``problems`` lists every problem found."""

    def __init__(self, path: object, problems: list[str]) -> None:
        self.path = str(path)
        self.problems = list(problems)
        shown = "; ".join(self.problems[:8]) + (f"; ... ({len(self.problems) - 8} more)" if len(self.problems) > 8 else "")
        super().__init__(f"{self.path}: {len(self.problems)} problem(s): {shown}")


@dataclass
class ChannelMapping:
    """One target channel: weighted source channels combined (sum, max or min), then gain, offset, curve and clamp."""

    target: str
    sources: list[tuple[str, float]]
    combine: str = "sum"
    gain: float = 1.0
    offset: float = 0.0
    clamp: tuple[float, float] | None = None
    curve: list[tuple[float, float]] | None = None
    note: str | None = None

    def as_document(self) -> dict[str, Any]:
        doc: dict[str, Any] = {"target": self.target,
                               "sources": [name if weight == 1.0 else {"channel": name, "weight": weight} for name, weight in self.sources]}
        if self.combine != "sum":
            doc["combine"] = self.combine
        if self.gain != 1.0:
            doc["gain"] = self.gain
        if self.offset != 0.0:
            doc["offset"] = self.offset
        doc["clamp"] = list(self.clamp) if self.clamp is not None else None
        if self.curve:
            doc["curve"] = [list(p) for p in self.curve]
        if self.note:
            doc["note"] = self.note
        return doc


@dataclass
class RetargetMap:
    """A parsed, checked retarget map."""

    name: str
    source_channels: list[str]
    target_channels: list[str]
    mappings: list[ChannelMapping]
    source_name_set: str | None = None
    target_name: str | None = None
    source_name: str | None = None
    description: str = ""
    path: str | None = None
    warnings: list[str] = field(default_factory=list)

    def mapping_for(self, target: str) -> ChannelMapping:
        return next(m for m in self.mappings if m.target == target)

    @property
    def used_sources(self) -> list[str]:
        """Source channels some mapping reads, in source order."""
        used = {name for m in self.mappings for name, _ in m.sources}
        return [n for n in self.source_channels if n in used]

    def as_document(self) -> dict[str, Any]:
        source: dict[str, Any] = {"name_set": self.source_name_set} if self.source_name_set else {"channels": list(self.source_channels)}
        if self.source_name and not self.source_name_set:
            source = {"name": self.source_name, **source}
        target: dict[str, Any] = {"channels": list(self.target_channels)}
        if self.target_name:
            target = {"name": self.target_name, **target}
        doc: dict[str, Any] = {"format": FORMAT_NAME, "version": self.version, "name": self.name}
        if self.description:
            doc["description"] = self.description
        doc.update(source=source, target=target, mappings=[m.as_document() for m in self.mappings])
        return doc

    @property
    def version(self) -> int:
        """The lowest format version that holds the map: 2 when a mapping combines by max or min."""
        return 2 if any(m.combine != "sum" for m in self.mappings) else 1

    @property
    def digest(self) -> str:
        """sha256 of the canonical JSON form (recorded in retargeted stores)."""
        return hashlib.sha256(json.dumps(self.as_document(), sort_keys=True).encode()).hexdigest()

    def compile(self, channels: list[str]) -> "CompiledMap":
        """Bind the map to a frames layout whose columns are ``channels`` (names of the source set)."""
        return CompiledMap(self, channels)


class CompiledMap:
    """A map bound to concrete source columns: ``apply(frames (T, C_src)) -> (T, C_tgt)`` float32."""

    def __init__(self, rmap: RetargetMap, columns: list[str]) -> None:
        index = {name: i for i, name in enumerate(columns)}
        self.missing = [n for n in rmap.used_sources if n not in index]
        self.n_targets = len(rmap.target_channels)
        self.weights = np.zeros((len(columns), self.n_targets), np.float64)
        self.gain = np.ones(self.n_targets)
        self.offset = np.zeros(self.n_targets)
        self.lo = np.full(self.n_targets, -np.inf)
        self.hi = np.full(self.n_targets, np.inf)
        self.curves: list[tuple[int, np.ndarray, np.ndarray]] = []
        # max/min targets: (target column, combine rule, source columns, weights); a missing source reads as 0
        self.extrema: list[tuple[int, str, np.ndarray, np.ndarray]] = []
        for j, target in enumerate(rmap.target_channels):
            m = rmap.mapping_for(target)
            self.gain[j], self.offset[j] = m.gain, m.offset
            if m.clamp is not None:
                self.lo[j], self.hi[j] = m.clamp
            if m.combine != "sum" and m.sources:
                present = [(index[name], weight) for name, weight in m.sources if name in index]
                absent = len(present) < len(m.sources)
                cols = np.array([c for c, _ in present] + ([-1] if absent else []), np.int64)
                ws = np.array([w for _, w in present] + ([0.0] if absent else []), np.float64)
                self.extrema.append((j, m.combine, cols, ws))
                continue
            for name, weight in m.sources:
                if name in index:
                    self.weights[index[name], j] += weight
            if m.curve:
                xs, ys = zip(*m.curve)
                self.curves.append((j, np.asarray(xs, np.float64), np.asarray(ys, np.float64)))
        self.columns = columns

    def apply(self, frames: np.ndarray, what: str = "retargeted frames") -> np.ndarray:
        """The target channels of ``frames``; NonFiniteError naming ``what`` when the map makes NaN/Inf
        (checked before the clamp, which would hide an overflow as the clamp's bound, and in float32)."""
        from fdtools.finite import require_finite

        # float64 throughout: a weight-1 single-source target reproduces its float32 source bit-exactly
        x = np.asarray(frames, np.float64)
        y = x @ self.weights
        for j, rule, cols, ws in self.extrema:
            terms = np.where(cols[None, :] >= 0, x[:, np.maximum(cols, 0)], 0.0) * ws
            y[:, j] = terms.max(axis=1) if rule == "max" else terms.min(axis=1)
        y = y * self.gain + self.offset
        for j, xs, ys in self.curves:
            y[:, j] = np.interp(y[:, j], xs, ys)
        with np.errstate(over="ignore"):
            require_finite(what, y.astype(np.float32))
        y = np.clip(y, self.lo, self.hi)
        return y.astype(np.float32)


# -- reading --------------------------------------------------------------------------------------

def read_map_document(path: str | Path) -> dict[str, Any]:
    """Parse a map file (YAML or JSON; YAML is read with ``safe_load``)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as err:
        raise ConfigError(f"{path}: retarget map not found") from err
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{path}: unreadable retarget map ({err})") from err
    try:
        doc = parse_json(text, path) if path.suffix.lower() == ".json" else parse_yaml(text, path)
    except FormatError as err:
        raise RetargetMapError(path, [err.problem]) from None
    return doc


def bundled_maps() -> dict[str, Path]:
    """Bundled map name -> file (``arkit52-to-vrm1``, ``beat51-to-arkit52``, ...)."""
    return {p.stem: p for p in sorted(BUNDLED_DIR.glob("*.yaml"))}


def resolve_map_path(name_or_path: str | Path) -> Path:
    """A map file path, or the file of a bundled map name."""
    path = Path(name_or_path)
    if path.exists():
        return path
    bundled = bundled_maps()
    if str(name_or_path) in bundled:
        return bundled[str(name_or_path)]
    raise ConfigError(f"{name_or_path}: retarget map not found (not a file, nor a bundled map: {', '.join(bundled)})")


def _channel_list(section: Any, where: str, problems: list[str]) -> tuple[list[str], str | None]:
    """Channels of a ``source``/``target`` section (a name set or an explicit list)."""
    if not isinstance(section, dict):
        return [], None
    set_name = section.get("name_set")
    channels = section.get("channels")
    names: list[str] = []
    if isinstance(set_name, str):
        if is_name_set(set_name):
            names = list(get_name_set(set_name).names)
        else:
            problems.append(f"{where}: unknown name set {set_name!r}")
    if isinstance(channels, list):
        explicit = [c for c in channels if isinstance(c, str)]
        if set_name is not None and names and explicit != names:
            problems.append(f"{where}: channels differ from name set {set_name!r}; give one or the other")
        names = names or explicit
        seen: set[str] = set()
        for name in explicit:
            if name in seen:
                problems.append(f"{where}: channel {name!r} listed twice")
            seen.add(name)
    return names, set_name if isinstance(set_name, str) else None


def _term(term: Any) -> tuple[Any, Any]:
    """(channel, weight) of a ``sources`` entry: a bare name (weight 1) or ``{channel, weight}``."""
    if isinstance(term, str):
        return term, 1.0
    if isinstance(term, dict):
        return term.get("channel"), term.get("weight", 1.0)
    return None, None


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_map_document(doc: Any, where: str = "<map>") -> tuple[RetargetMap | None, list[str]]:
    """Check a parsed map document; return (the map when there is no problem, every problem found)."""
    if not isinstance(doc, dict):
        return None, ["the map is not a mapping (object)"]
    version = doc.get("version")
    if isinstance(version, int) and not isinstance(version, bool) and version > max(FORMAT_VERSIONS):
        return None, [f"map format version {version} is newer than this fdtools reads ({', '.join(map(str, FORMAT_VERSIONS))})"]
    problems = validate_against(f"retarget-map-v{2 if version == 2 else 1}", doc)
    sources, source_set = _channel_list(doc.get("source"), "source", problems)
    targets, _ = _channel_list(doc.get("target"), "target", problems)
    defaults = doc.get("defaults") if isinstance(doc.get("defaults"), dict) else {}
    known_sources, known_targets = set(sources), set(targets)
    mappings: list[ChannelMapping] = []
    mapped: dict[str, int] = {}
    raw_mappings = doc.get("mappings") if isinstance(doc.get("mappings"), list) else []
    for i, entry in enumerate(raw_mappings):
        if not isinstance(entry, dict):
            continue
        target = entry.get("target")
        label = f"mappings[{i}]" + (f" (target {target!r})" if isinstance(target, str) else "")
        if isinstance(target, str):
            if target in mapped:
                problems.append(f"{label}: target mapped twice (also mappings[{mapped[target]}])")
            else:
                mapped[target] = i
            if targets and target not in known_targets:
                hint = suggest(target, targets)
                problems.append(f"{label}: {target!r} is not a target channel" + (f" (did you mean {hint!r}?)" if hint else ""))
        terms: list[tuple[str, float]] = []
        seen_sources: set[str] = set()
        for term in entry.get("sources", []) if isinstance(entry.get("sources"), list) else []:
            name, weight = _term(term)
            if not isinstance(name, str):
                continue
            if name in seen_sources:
                problems.append(f"{label}: source {name!r} listed twice")
            seen_sources.add(name)
            if sources and name not in known_sources:
                hint = suggest(name, sources)
                problems.append(f"{label}: unknown source channel {name!r}" + (f" (did you mean {hint!r}?)" if hint else ""))
            if not _number(weight):
                problems.append(f"{label}: weight of {name!r} is not a finite number")
                weight = 0.0
            terms.append((name, float(weight)))
        combine = entry.get("combine", "sum")
        if combine not in COMBINE_RULES:
            combine = "sum"  # the schema already reported it (or a v1 map used it)
        values = {k: entry.get(k, defaults.get(k)) for k in ("gain", "offset", "clamp", "curve")}
        for key in ("gain", "offset"):
            if values[key] is not None and not _number(values[key]):
                problems.append(f"{label}: {key} is not a finite number")
                values[key] = None
        clamp = values["clamp"]
        if clamp is not None:
            if not (isinstance(clamp, list) and len(clamp) == 2 and all(_number(v) for v in clamp)):
                problems.append(f"{label}: clamp must be [lo, hi] with finite numbers")
                clamp = None
            elif clamp[0] > clamp[1]:
                problems.append(f"{label}: clamp range [{clamp[0]}, {clamp[1]}] is empty (lo > hi)")
                clamp = None
        curve = values["curve"]
        if curve is not None:
            points = curve if isinstance(curve, list) else []
            ok = len(points) >= 2 and all(isinstance(p, list) and len(p) == 2 and all(_number(v) for v in p) for p in points)
            if not ok:
                problems.append(f"{label}: curve must be at least two [x, y] points of finite numbers")
                curve = None
            elif any(b[0] <= a[0] for a, b in zip(points, points[1:])):
                problems.append(f"{label}: curve x values must increase strictly")
                curve = None
        if isinstance(target, str):
            mappings.append(ChannelMapping(
                target=target, sources=terms, combine=combine,
                gain=float(values["gain"]) if values["gain"] is not None else 1.0,
                offset=float(values["offset"]) if values["offset"] is not None else 0.0,
                clamp=(float(clamp[0]), float(clamp[1])) if clamp is not None else None,
                curve=[(float(x), float(y)) for x, y in curve] if curve is not None else None,
                note=entry.get("note") if isinstance(entry.get("note"), str) else None,
            ))
    unmapped = [t for t in targets if t not in mapped]
    if unmapped:
        shown = ", ".join(repr(t) for t in unmapped[:20]) + (f" ... ({len(unmapped)} in all)" if len(unmapped) > 20 else "")
        problems.append(f"target channel(s) without a mapping: {shown}")
    if problems:
        return None, problems
    order = {t: i for i, t in enumerate(targets)}
    rmap = RetargetMap(
        name=str(doc["name"]), source_channels=sources, target_channels=targets,
        mappings=sorted(mappings, key=lambda m: order[m.target]), source_name_set=source_set,
        target_name=doc["target"].get("name"), source_name=doc["source"].get("name"), description=str(doc.get("description", "")),
    )
    constant = [m for m in rmap.mappings if not m.sources]
    if targets and len(constant) == len(targets):  # drives nothing: the map would animate a still face
        return None, [f"no target channel has a source: all {len(targets)} are constants (nothing is mapped; "
                      "were the names matched? `fdtools retarget init` matches them)"]
    if 2 * len(constant) > len(targets):
        rmap.warnings = [f"only {len(targets) - len(constant)} of {len(targets)} target channels have a source; "
                         f"constant (unmapped): {', '.join(m.target for m in constant)}"]
    else:
        rmap.warnings = [f"target {m.target!r} has no source: constant {m.offset:g}" for m in constant]
    return rmap, []


def check_against(rmap: RetargetMap, *, rig: list[str] | None = None, dataset_channels: list[str] | None = None) -> list[str]:
    """Problems of a valid map against a concrete rig (its channel list) and/or a dataset's channels."""
    problems = []
    if rig is not None:
        targets = set(rmap.target_channels)
        lacking = [n for n in rig if n not in targets]
        unknown = [n for n in rmap.target_channels if n not in set(rig)]
        if lacking:
            problems.append(f"rig channel(s) the map does not drive: {', '.join(lacking[:20])}" + (" ..." if len(lacking) > 20 else ""))
        if unknown:
            problems.append(f"map target(s) the rig does not have: {', '.join(unknown[:20])}" + (" ..." if len(unknown) > 20 else ""))
    if dataset_channels is not None:
        from fdtools.retarget.apply import bind_columns

        missing = rmap.compile(bind_columns(dataset_channels, rmap.source_channels)).missing
        if missing:
            problems.append(f"source channel(s) the dataset lacks: {', '.join(missing[:20])}" + (" ..." if len(missing) > 20 else ""))
    return problems


def load_map(name_or_path: str | Path) -> RetargetMap:
    """Load and check a map file or bundled map; raises :class:`RetargetMapError` listing every problem."""
    path = resolve_map_path(name_or_path)
    rmap, problems = check_map_document(read_map_document(path), str(path))
    if rmap is None:
        raise RetargetMapError(path, problems)
    rmap.path = str(path)
    return rmap


def save_map(rmap: RetargetMap, path: str | Path, *, header: str | None = None) -> Path:
    """Write ``rmap`` as YAML (or JSON for a ``.json`` path), atomically."""
    path = Path(path)
    doc = rmap.as_document()
    if path.suffix.lower() == ".json":
        text = json.dumps(doc, indent=2) + "\n"
    else:
        text = yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=120)
        if header:
            text = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines()) + text
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    return path
