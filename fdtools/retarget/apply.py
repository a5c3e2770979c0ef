"""``fdtools retarget apply``: write a new store dataset holding the target rig's channels.

The source dataset's channels are bound to the map's source names by exact name, else by canonical
key (so a map written for ``livelink`` PascalCase names applies to a store of camelCase ARKit
channels). Sequences are converted one at a time and written through
:class:`fdtools.store.writer.DatasetWriter` (atomic: the output appears only when complete). Audio,
timestamps, the validity mask, labels, provenance columns and notes are kept, and the source dataset's splits are
copied, so a retargeted dataset can be evaluated, exported or trained on like the original.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from fdtools.errors import ConfigError
from fdtools.formats.base import DatasetDescription, SourceSequence
from fdtools.retarget.init import pick_dataset
from fdtools.retarget.mapfile import CompiledMap, RetargetMap
from fdtools.retarget.matching import canonical_key
from fdtools.rigs.arkit import arkit_channel_groups, canonicalize_names
from fdtools.rigs.ray import ray_channel_groups

if TYPE_CHECKING:
    from fdtools.rigs.blinks import UpperFace

MISSING_POLICIES = ("error", "zero")


def bind_columns(dataset_channels: list[str], map_sources: list[str]) -> list[str]:
    """For each dataset channel, the map source name it stands for (itself when none does)."""
    known = set(map_sources)
    by_key: dict[Any, list[str]] = {}
    for name in map_sources:
        by_key.setdefault(canonical_key(name), []).append(name)
    bound, taken = [], set(c for c in dataset_channels if c in known)
    for channel in dataset_channels:
        if channel in known:
            bound.append(channel)
            continue
        candidates = [n for n in by_key.get(canonical_key(channel), []) if n not in taken]
        if len(candidates) == 1:
            taken.add(candidates[0])
            bound.append(candidates[0])
        else:
            bound.append(channel)
    return bound


def target_channel_groups(names: list[str]) -> dict[str, list[str]]:
    """ARKit groups when every target is an ARKit name (in its own spelling), Ray-rig groups for
    ``control.attribute`` names, none otherwise."""
    canonical, unknown = canonicalize_names(names, rotations=True)
    if not unknown:
        back = dict(zip(canonical, names))
        return {g: [back[n] for n in members] for g, members in arkit_channel_groups(canonical).items()}
    if all("." in n for n in names):
        return ray_channel_groups(names)
    return {}


def retarget_description(source: Any, rmap: RetargetMap, missing: list[str]) -> DatasetDescription:
    ranges = {m.target: m.clamp for m in rmap.mappings if m.clamp is not None}
    return DatasetDescription(
        kind="rig",
        fps=source.fps,
        units=source.units,
        source_format="retarget",
        coordinates=f"target rig channels of retarget map {rmap.name!r}",
        normalization=dict(source.normalization or {"recipe": "none"}),
        channel_names=list(rmap.target_channels),
        channel_groups=target_channel_groups(list(rmap.target_channels)),
        channel_ranges=ranges or None,
        extra={
            "annotation_type": f"retarget:{rmap.target_name or rmap.name}",
            "retarget": {
                "map": rmap.name,
                "map_path": rmap.path,
                "map_sha256": rmap.digest,
                "source_store": str(source.store.path),
                "source_dataset": source.name,
                "source_fingerprint": source.fingerprint,
                "source_channels": source.channel_names,
                "missing_sources_zeroed": missing,
            },
        },
    )


@dataclass
class ApplyPlan:
    """A checked retarget: the source dataset, the map bound to its columns, what is read as 0."""

    store: Path
    ds: Any
    rmap: RetargetMap
    compiled: CompiledMap
    missing_policy: str


def plan_apply(store: str | Path, rmap: RetargetMap, *, dataset: str | None = None, missing: str = "error") -> ApplyPlan:
    """Bind ``rmap`` to a rig dataset of ``store``; raises before anything is written when it cannot apply."""
    from fdtools.store.reader import open_store

    if missing not in MISSING_POLICIES:
        raise ConfigError(f"missing-sources policy must be one of {', '.join(MISSING_POLICIES)}, got {missing!r}")
    source_store = open_store(store)
    ds_name = pick_dataset(source_store, dataset, kind="rig")
    ds = source_store[ds_name]
    if ds.kind != "rig" or not ds.channel_names:
        raise ConfigError(f"{store}/{ds_name}: only rig datasets (named channels) can be retargeted; this one is {ds.kind}")
    compiled = rmap.compile(bind_columns(ds.channel_names, rmap.source_channels))
    if compiled.missing and missing == "error":
        raise ConfigError(
            f"{store}/{ds_name}: map {rmap.name!r} reads {len(compiled.missing)} channel(s) the dataset lacks: "
            f"{', '.join(compiled.missing[:12])}{' ...' if len(compiled.missing) > 12 else ''} (use --missing-sources zero to read them as 0)")
    return ApplyPlan(Path(store), ds, rmap, compiled, missing)


def run_apply(plan: ApplyPlan, out: str | Path, *, name: str | None = None, overwrite: bool = False,
              on_sequence: Callable[[str], None] | None = None, upper_face: "UpperFace | None" = None) -> dict[str, Any]:
    """Write the retargeted dataset ``name`` (default: the source dataset's) into store ``out``.

    ``upper_face`` (a map to ARKit names) adds blinks and eye darts to the retargeted frames where
    they hold the eyes still (:mod:`fdtools.rigs.blinks`), as ``fdtools animate`` does."""
    from fdtools.store.writer import DatasetWriter

    ds, rmap, compiled = plan.ds, plan.rmap, plan.compiled
    out_name = name or ds.name
    desc = retarget_description(ds, rmap, compiled.missing)
    resume_key = hashlib.sha256(f"{ds.fingerprint}:{rmap.digest}:{plan.missing_policy}".encode()).hexdigest()
    provenance = {"source_root": str(plan.store), "source_dataset": ds.name, "retarget_map": rmap.name, "retarget_map_sha256": rmap.digest,
                  **({"blinks": upper_face.settings()} if upper_face is not None else {})}
    if upper_face is not None:
        resume_key = hashlib.sha256(f"{resume_key}:{upper_face.settings()}".encode()).hexdigest()
    frames_written = 0
    with DatasetWriter(out, out_name, desc, provenance=provenance, resume_key=resume_key, overwrite=overwrite) as writer:
        done = writer.done_names
        for seq in ds:
            if seq.name not in done:
                row = seq.row
                writer.add(SourceSequence(
                    name=seq.name, subject=seq.subject, frames=_retargeted(compiled, seq, upper_face), fps=seq.fps,
                    source_file=row["source_file"], source_sha256=row["source_sha256"], sentence=seq.sentence,
                    audio=seq.audio if seq.n_samples else None, audio_source_rate=int(row["audio_source_rate"]) or None,
                    audio_file=row["audio_file"] or None, labels=dict(seq.labels), timestamps=seq.timestamps,
                    notes={**seq.notes, "retarget_map": rmap.name},
                    valid=seq.valid.astype(bool) if ds.has_filled_frames else None,  # filled frames stay marked
                ))
            frames_written += seq.n_frames
            if on_sequence is not None:
                on_sequence(seq.name)
    copied = copy_splits(ds, out, out_name)
    return {"store": str(out), "dataset": out_name, "source": f"{plan.store}/{ds.name}", "map": rmap.name, "sequences": len(ds),
            "frames": frames_written, "channels": len(rmap.target_channels), "missing_sources_zeroed": compiled.missing,
            "splits_copied": copied, "warnings": list(rmap.warnings)}


def _retargeted(compiled: CompiledMap, seq: Any, upper_face: "UpperFace | None") -> Any:
    frames = compiled.apply(seq.frames, f"{seq.name}: frames retargeted")
    return upper_face.apply(seq.name, frames) if upper_face is not None else frames


def apply_map(store: str | Path, rmap: RetargetMap, out: str | Path, *, dataset: str | None = None, name: str | None = None,
              missing: str = "error", overwrite: bool = False,
              on_sequence: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Retarget one rig dataset of ``store`` into dataset ``name`` (default: the same name) of store ``out``."""
    plan = plan_apply(store, rmap, dataset=dataset, missing=missing)
    return run_apply(plan, out, name=name, overwrite=overwrite, on_sequence=on_sequence)


def copy_splits(source: Any, out: str | Path, name: str) -> list[str]:
    """Copy every split scheme of ``source`` onto dataset ``name`` of store ``out``."""
    from fdtools.store.reader import open_store

    schemes = source.attrs.get("splits", {})
    if not schemes:
        return []
    target = open_store(out, mode="r+")[name]
    for scheme, info in schemes.items():
        target.write_split(scheme, info["splits"], params=info.get("params"), seed=info.get("seed"))
    return list(schemes)
