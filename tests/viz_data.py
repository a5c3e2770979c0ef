"""Small stores for the render and view tests: an ingested synthetic BIWI + BEAT store and a
"predictions" store in the layout `fdtools sample` writes (names like ``e01@F1#0``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fdtools import open_store
from fdtools.formats.base import DatasetDescription, SourceSequence
from fdtools.ingest import ingest
from fdtools.store import DatasetWriter
from fdtools.synth import get_synth


def build_ground_truth(root: Path) -> Path:
    store = root / "gt.zarr"
    for fmt, options in (("biwi", {"subjects": 1, "sentences": 2, "seconds": 1.5, "vertices": 300}),
                         ("beat", {"subjects": 1, "sentences": 1, "seconds": 2.0})):
        write, defaults = get_synth(fmt)
        src = root / f"src_{fmt}"
        write(src, **{**defaults, **options})
        ingest_options = {"vertices": 300} if fmt == "biwi" else {}
        ingest(fmt, src, store, name=fmt, options=ingest_options, regions=src / "regions" if (src / "regions").is_dir() else None, command="test")
    return store


def build_predictions(gt_store: Path, root: Path, dataset: str = "biwi", noise: float = 2.0) -> tuple[Path, dict[str, str]]:
    """A store whose sequence is the first ground-truth one plus noise, named as `fdtools sample` names
    predictions: ``<clip>@<condition>#<k>``."""
    ds = open_store(gt_store)[dataset]
    first = ds.sequence(ds.sequences[0])
    desc = DatasetDescription(kind=ds.kind, fps=ds.fps, units=ds.units, source_format="sample", n_vertices=ds.n_vertices,
                              faces=ds.faces, topology_id=ds.topology_id, templates=dict(ds.templates),
                              channel_names=ds.channel_names, channel_groups=ds.channel_groups)
    rng = np.random.default_rng(0)
    names = {}
    store = root / "pred.zarr"
    with DatasetWriter(store, dataset, desc, provenance={"command": "test"}, resume_key="pred") as writer:
        for seq in (first,):
            name = f"{seq.name}@{seq.subject}#0"
            names[seq.name] = name
            frames = seq.frames + rng.normal(scale=noise, size=seq.frames.shape).astype(np.float32)
            writer.add(SourceSequence(name=name, subject=seq.subject, sentence=seq.sentence, frames=frames, fps=seq.fps,
                                      source_file="sampled", source_sha256="0" * 64, audio=seq.audio, audio_source_rate=16000, labels={}))
    return store, names
