"""``fdtools retarget mesh`` and ``retarget solve``: rig frames on a blendshape basis, and back.

* :func:`run_mesh` evaluates a rig dataset on a basis (channels bound to shapes by name) and writes a
  vertex dataset: the basis's faces, its neutral as every subject's template, frames streamed in
  chunks, audio, labels and splits kept. ``render``, ``view``, ``evaluate`` and the mesh exports read
  it as any vertex dataset.
* :func:`run_solve` fits per-frame weights in [0, 1] to a vertex dataset of the basis's topology
  (:class:`fdtools.basis.solve.BlendshapeSolver`) and writes a rig dataset that names its basis.

Both check everything (topology, names, options) before writing, and write through
:class:`fdtools.store.writer.DatasetWriter` (atomic).
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any, Callable

import numpy as np

from fdtools.basis.model import BlendshapeBasis, arkit_channels_of, bind_channels
from fdtools.basis.solve import BlendshapeSolver, SolveOptions, SolveReport, options_dict
from fdtools.basis.storage import basis_digest, basis_reference
from fdtools.errors import ConfigError
from fdtools.formats.base import DatasetDescription, RegionSet, SourceSequence
from fdtools.retarget.apply import copy_splits, target_channel_groups
from fdtools.retarget.init import pick_dataset

CHUNK_FRAMES = 256
NEUTRALS = ("basis", "template")


def _row_fields(seq: Any) -> dict[str, Any]:
    row = seq.row
    return dict(source_file=row["source_file"], source_sha256=row["source_sha256"], sentence=seq.sentence,
                audio=seq.audio if seq.n_samples else None, audio_source_rate=int(row["audio_source_rate"]) or None,
                audio_file=row["audio_file"] or None, labels=dict(seq.labels))


def run_mesh(store: str | Path, basis: BlendshapeBasis, out: str | Path, *, dataset: str | None = None, name: str | None = None,
             overwrite: bool = False, on_sequence: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Write the vertex dataset of rig dataset ``dataset`` of ``store`` evaluated on ``basis``."""
    from fdtools.store.reader import open_store
    from fdtools.store.writer import DatasetWriter

    source = open_store(store)
    ds = source[pick_dataset(source, dataset, kind="rig")]
    where = f"{store}/{ds.name}"
    if ds.kind != "rig" or not ds.channel_names:
        raise ConfigError(f"{where}: retarget mesh evaluates rig datasets (named channels); this one is {ds.kind}")
    binding = bind_channels(ds.channel_names, basis, where=where)
    reference = basis_reference(basis)
    desc = DatasetDescription(
        kind="vertex", fps=ds.fps, units=basis.units, source_format="retarget-mesh", coordinates="as the basis",
        n_vertices=basis.n_vertices, faces=basis.faces, topology_id=f"basis-{reference['sha256'][:16]}",
        templates={s: basis.neutral for s in ds.subjects},
        regions={k: RegionSet(np.asarray(v, np.int64), source="basis") for k, v in basis.regions.items()},
        extra={"annotation_type": "retarget:mesh", "basis": reference, "binding": binding.as_dict(),
               "source_store": str(store), "source_dataset": ds.name, "source_fingerprint": ds.fingerprint},
    )
    out_name = name or ds.name
    resume_key = hashlib.sha256(f"{ds.fingerprint}:{reference['sha256']}".encode()).hexdigest()
    deltas = basis.deltas.reshape(basis.n_shapes, -1)
    neutral = basis.neutral.reshape(-1)
    frames_written = 0

    def chunks(seq: Any):
        for start in range(0, seq.n_frames, CHUNK_FRAMES):
            weights = binding.shape_weights(seq.read_frames(start, min(seq.n_frames, start + CHUNK_FRAMES)))
            yield weights @ deltas + neutral

    with DatasetWriter(out, out_name, desc, provenance={"source_root": str(store), "source_dataset": ds.name, "basis": basis.source},
                       resume_key=resume_key, overwrite=overwrite) as writer:
        done = writer.done_names
        for seq in ds:
            if seq.name not in done:
                placeholder = np.zeros((0, 3 * basis.n_vertices), np.float32)  # frames arrive through chunks()
                writer.add_streamed(SourceSequence(name=seq.name, subject=seq.subject, frames=placeholder, fps=seq.fps, timestamps=seq.timestamps,
                                                   valid=seq.valid.astype(bool) if ds.has_filled_frames else None, **_row_fields(seq)),
                                    chunks(seq), notes={**seq.notes, "basis": basis.source})
            frames_written += seq.n_frames
            if on_sequence is not None:
                on_sequence(seq.name)
    copied = copy_splits(ds, out, out_name)
    return {"store": str(out), "dataset": out_name, "source": where, "basis": basis.source, "sequences": len(ds), "frames": frames_written,
            "vertices": basis.n_vertices, "shapes_driven": basis.n_shapes - len(binding.unbound_shapes),
            "shapes_held_at_zero": binding.unbound_shapes, "channels_unused": binding.unused_channels, "splits_copied": copied}


def solve_channel_names(basis: BlendshapeBasis, channels: str) -> list[str]:
    """The channels a solve writes: ``auto`` (ARKit names where the shapes are ARKit shapes), ``shapes``
    (the shape names as they are) or a built-in name set (``arkit52``, ``livelink`` ...)."""
    from fdtools.retarget.namesets import get_name_set

    if channels == "auto":
        return arkit_channels_of(basis.names)
    if channels == "shapes":
        return list(basis.names)
    return list(get_name_set(channels).names)


def check_topology(ds: Any, basis: BlendshapeBasis, where: str) -> None:
    """ConfigError unless the vertex dataset ``ds`` has the basis's vertex count (and faces, when both have them)."""
    if ds.n_vertices != basis.n_vertices:
        raise ConfigError(f"{where}: mesh sequence of another topology: {ds.n_vertices} vertices, basis {basis.source} has {basis.n_vertices}")
    faces = ds.faces
    if faces is not None and basis.faces is not None and (faces.shape != basis.faces.shape or not np.array_equal(faces, basis.faces)):
        raise ConfigError(f"{where}: mesh sequence of another topology: its {len(faces)} faces differ from the basis's {len(basis.faces)}")


def run_solve(store: str | Path, basis: BlendshapeBasis, out: str | Path, *, dataset: str | None = None, name: str | None = None,
              channels: str = "auto", mask: str | None = None, neutral: str = "basis", options: SolveOptions = SolveOptions(),
              overwrite: bool = False, on_sequence: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Write the rig dataset of weights solved from vertex dataset ``dataset`` of ``store`` on ``basis``."""
    from fdtools.store.reader import open_store
    from fdtools.store.writer import DatasetWriter

    if neutral not in NEUTRALS:
        raise ConfigError(f"--neutral must be one of {', '.join(NEUTRALS)}, got {neutral!r}")
    source = open_store(store)
    ds = source[pick_dataset(source, dataset, kind="vertex")]
    where = f"{store}/{ds.name}"
    if ds.kind != "vertex":
        raise ConfigError(f"{where}: retarget solve fits vertex datasets; this one is {ds.kind}")
    check_topology(ds, basis, where)
    names = solve_channel_names(basis, channels)
    vertices = None
    if mask is not None:
        vertices = ds.regions[mask] if mask in ds.regions else basis.region(mask)
    solver = BlendshapeSolver(basis, names, mask=vertices, options=options)
    templates = ds.templates
    if neutral == "template":
        lacking = [s for s in ds.subjects if s not in templates]
        if lacking:
            raise ConfigError(f"{where}: --neutral template, but subject(s) {', '.join(lacking)} have no template")
    reference = basis_reference(basis)
    desc = DatasetDescription(
        kind="rig", fps=ds.fps, units="unitless", source_format="retarget-solve",
        coordinates=f"blendshape weights solved on basis {basis.source}",
        channel_names=names, channel_groups=target_channel_groups(names), channel_ranges={n: (0.0, 1.0) for n in names},
        extra={"annotation_type": "retarget:solve", "basis": reference, "solve": {**options_dict(options), "mask": mask, "neutral": neutral,
               "channels": channels, "unobservable": solver.unobservable, "unbound_shapes": solver.binding.unbound_shapes},
               "source_store": str(store), "source_dataset": ds.name, "source_fingerprint": ds.fingerprint},
    )
    out_name = name or ds.name
    resume_key = hashlib.sha256(f"{ds.fingerprint}:{basis_digest(basis)}:{desc.extra['solve']}".encode()).hexdigest()
    total = SolveReport()
    per_sequence = []
    with DatasetWriter(out, out_name, desc, provenance={"source_root": str(store), "source_dataset": ds.name, "basis": basis.source},
                       resume_key=resume_key, overwrite=overwrite) as writer:
        done = writer.done_names
        for seq in ds:
            if seq.name not in done:
                ref = templates[seq.subject] if neutral == "template" else None
                parts = [solver.project(seq.read_frames(s, min(seq.n_frames, s + CHUNK_FRAMES)), ref, in_place=True)
                         for s in range(0, seq.n_frames, CHUNK_FRAMES)]
                projected, sq_norms = np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
                bad = np.nonzero(~(np.isfinite(projected).all(axis=1) & np.isfinite(sq_norms)))[0]
                if len(bad):
                    raise ConfigError(f"{where}/{seq.name}: frame {int(bad[0])} has non-finite vertex coordinates ({len(bad)} such frames)")
                weights, report = solver.solve(projected, sq_norms)
                total.merge(report)
                per_sequence.append({"sequence": seq.name, **report.as_dict()})
                writer.add(SourceSequence(name=seq.name, subject=seq.subject, frames=weights, fps=seq.fps, timestamps=seq.timestamps,
                                          notes={**seq.notes, "basis": basis.source, "solve_residual_rms_max": report.as_dict()["residual_rms_max"]},
                                          valid=seq.valid.astype(bool) if ds.has_filled_frames else None, **_row_fields(seq)))
            if on_sequence is not None:
                on_sequence(seq.name)
    copied = copy_splits(ds, out, out_name)
    return {"store": str(out), "dataset": out_name, "source": where, "basis": basis.source, "sequences": len(ds), "channels": names,
            "unobservable_channels": solver.unobservable, "shapes_not_solved": solver.binding.unbound_shapes, "mask": mask,
            "options": options_dict(options), "solve": total.as_dict(), "per_sequence": per_sequence, "splits_copied": copied}
