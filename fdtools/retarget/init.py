"""``fdtools retarget init``: a starter map from a source name set (or store) to a target rig, by name.

Every target channel gets a mapping: a matched source with weight 1 (clamped to [0, 1] when the
source is an ARKit blendshape weight), or, when nothing matched, no source (a constant 0) with a
note saying so. Fuzzy guesses carry a note with their score, so they are easy to review.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fdtools.errors import ConfigError
from fdtools.retarget.mapfile import ChannelMapping, RetargetMap
from fdtools.retarget.matching import DEFAULT_CUTOFF, NameMatch, match_names
from fdtools.retarget.namesets import NAME_SETS, get_name_set, is_name_set
from fdtools.retarget.rigfiles import RigChannels
from fdtools.rigs.arkit import ARKIT_52, canonicalize_names

_BLENDSHAPES = set(ARKIT_52)


@dataclass
class SourceChannels:
    """The source side of a map: channel names, the built-in set they equal (if any), a label."""

    names: list[str]
    name_set: str | None
    label: str


def pick_dataset(store: Any, dataset: str | None, *, kind: str | None = None) -> str:
    """The dataset to use: ``dataset`` if given, else the store's only dataset (of ``kind``)."""
    if dataset is not None:
        store[dataset]  # raises a StoreError naming the datasets when absent
        return dataset
    names = [ds.name for ds in store if kind is None or ds.kind == kind]
    if len(names) != 1:
        what = f"{kind} datasets" if kind else "datasets"
        raise ConfigError(f"{store.path}: {len(names)} {what} ({', '.join(names) or 'none'}); choose one with --dataset")
    return names[0]


def source_channels(source: str, *, dataset: str | None = None) -> SourceChannels:
    """A built-in name set (``arkit52`` ...) or a store path (its rig dataset's channel names)."""
    if is_name_set(source) and not Path(source).exists():
        name_set = get_name_set(source)
        return SourceChannels(list(name_set.names), name_set.name, name_set.name)
    if not Path(source).exists():
        raise ConfigError(f"{source}: neither a built-in name set ({', '.join(NAME_SETS)}) nor a store")
    from fdtools.store.reader import open_store

    store = open_store(source)
    name = pick_dataset(store, dataset, kind="rig")
    names = store[name].channel_names
    if not names:
        raise ConfigError(f"{source}/{name}: a {store[name].kind} dataset has no channel names to retarget")
    same = next((s.name for s in NAME_SETS.values() if list(s.names) == names), None)
    return SourceChannels(names, same, same or name)


def _is_blendshape_weight(name: str) -> bool:
    canonical, _ = canonicalize_names([name])
    return canonical[0] in _BLENDSHAPES


def init_map(source: SourceChannels, target: RigChannels, *, cutoff: float = DEFAULT_CUTOFF,
             name: str | None = None) -> tuple[RetargetMap, list[NameMatch]]:
    """A starter map from ``source`` to ``target`` and how each target channel was matched."""
    if not 0.0 < cutoff <= 1.0:
        raise ConfigError(f"fuzzy cutoff must be in (0, 1], got {cutoff}")
    matches = match_names(source.names, list(target.names), cutoff=cutoff)
    mappings = []
    for m in matches:
        if m.source is None:
            hint = f"; closest: {', '.join(m.alternatives)}" if m.alternatives else ""
            mappings.append(ChannelMapping(m.target, [], clamp=None, note=f"no source matched: constant 0, edit me{hint}"))
            continue
        clamp = (0.0, 1.0) if _is_blendshape_weight(m.source) else None
        note = f"fuzzy match (score {m.score:.2f}): check" if m.method == "fuzzy" else None
        mappings.append(ChannelMapping(m.target, [(m.source, 1.0)], clamp=clamp, note=note))
    target_label = Path(target.path).stem
    rmap = RetargetMap(
        name=name or f"{source.label}-to-{target_label}",
        source_channels=list(source.names), target_channels=list(target.names), mappings=mappings,
        source_name_set=source.name_set, target_name=target_label,
        description=f"starter map written by fdtools retarget init from {source.label} to {target.path} ({target.kind})",
    )
    return rmap, matches


def summarize_matches(matches: list[NameMatch]) -> dict[str, Any]:
    counts: dict[str, int] = {}
    for m in matches:
        counts[m.method] = counts.get(m.method, 0) + 1
    return {
        "counts": counts,
        "guessed": [m.as_dict() for m in matches if m.method == "fuzzy"],
        "unmapped": [m.as_dict() for m in matches if m.method == "none"],
    }
