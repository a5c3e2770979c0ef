"""Tiny in-memory datasets written straight through the store writer (no source format involved)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fdtools.formats.base import DatasetDescription, RegionSet, SourceSequence
from fdtools.store import DatasetWriter

AUDIO_RATE = 16_000


def vertex_description(n_vertices: int = 40, subjects=("F1", "F2"), seed: int = 0) -> DatasetDescription:
    rng = np.random.default_rng(seed)
    faces = np.array([[i, i + 1, i + 2] for i in range(n_vertices - 2)])
    return DatasetDescription(
        kind="vertex", fps=25.0, units="mm", source_format="toy", n_vertices=n_vertices, faces=faces, topology_id=f"toy_{n_vertices}",
        templates={s: rng.normal(size=(n_vertices, 3)).astype(np.float32) for s in subjects},
        regions={"lips": RegionSet(np.arange(0, 10)), "upper_face": RegionSet(np.arange(20, 30))},
    )


def rig_description(names=("jawOpen", "mouthClose", "eyeBlinkLeft", "browInnerUp")) -> DatasetDescription:
    return DatasetDescription(
        kind="rig", fps=60.0, units="unitless", source_format="toy", channel_names=list(names),
        channel_groups={"mouth": list(names[:2]), "upper_face": list(names[2:])},
    )


def toy_sequences(desc: DatasetDescription, n: int, seed: int = 0, subjects=("F1", "F2")):
    rng = np.random.default_rng(seed)
    for i in range(n):
        n_frames = int(rng.integers(20, 80))
        frames = rng.normal(size=(n_frames, desc.n_channels)).astype(np.float32)
        audio = rng.uniform(-0.5, 0.5, size=int(round(n_frames * AUDIO_RATE / desc.fps))).astype(np.float32)
        subject = subjects[i % len(subjects)]
        stamps = np.arange(n_frames) / desc.fps if desc.kind == "rig" else None
        yield SourceSequence(
            name=f"{subject}_e{i + 1:02d}", subject=subject, sentence=f"e{i + 1:02d}", frames=frames, fps=desc.fps, source_file=f"src/{i}.bin",
            source_sha256=f"{i:064x}", audio=audio, audio_source_rate=44100, labels={"emotional": True, "index": i + 1}, timestamps=stamps,
        )


def write_toy(store: Path, name: str, desc: DatasetDescription, n: int = 6, seed: int = 0) -> list[SourceSequence]:
    seqs = list(toy_sequences(desc, n, seed))
    with DatasetWriter(store, name, desc, provenance={"command": "test"}, resume_key=f"toy-{seed}") as writer:
        for seq in seqs:
            writer.add(seq)
    return seqs


def one_rig_sequence(store: Path, names=("jawOpen", "eyeBlinkLeft")):
    """A toy rig dataset ``toy`` of one sequence with channels ``names``: ``(dataset, sequence)``."""
    from fdtools import open_store

    write_toy(store, "toy", rig_description(names=names), n=1)
    ds = open_store(store)["toy"]
    return ds, ds.sequence(ds.sequences[0])
