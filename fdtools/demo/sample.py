"""The sampling half of ``fdtools demo``: animation for the held-out test audio and for real speech.

Each demo run samples its test split (every test sequence under its own subject when the run saw
that subject, else the run's default) and the real recordings in ``../shared/data/audio`` when that
folder is present, into one animation store, ``DEMO/predictions.zarr``, a dataset per run.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable


def real_speech_files() -> list[Path]:
    """The real recordings in ``../shared/data/audio`` (empty when that folder is absent)."""
    from fdtools.sample import find_audio_files
    from fdtools.synth.face_model import shared_data_dir

    shared = shared_data_dir()
    speech = shared / "audio" if shared is not None else None
    return find_audio_files(speech) if speech is not None and speech.is_dir() else []


def _speech_clips(files: list[Path]) -> list[Any]:
    from fdtools.sample import ClipSource

    return [ClipSource.from_file(f, name=f"speech_{f.stem}") for f in files]


def sample_demo_run(run_dir: Path, store: Path, dataset: str, out: Path, *, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Sample the run's test split and the shared real speech into ``out``; returns the report summary."""
    from fdtools import open_store
    from fdtools.sample import ClipSource, load_run, sample_to_store
    from fdtools.splits import member_name

    run = load_run(run_dir)
    ds = open_store(store)[dataset]
    split = run.meta["split"]
    names = list(dict.fromkeys(member_name(m) for m in ds.splits[split["scheme"]][split["test"]]))
    seen = all(ds.row(n)["subject"] in run.train_subjects for n in names)
    report = sample_to_store(run, [ClipSource.from_store_sequence(ds, n) for n in names], out, conditions="own" if seen else None,
                             overwrite=True, dataset=dataset)
    summary = report.as_dict()
    files = real_speech_files()
    if files:
        extra = sample_to_store(run, _speech_clips(files), out, append=True, dataset=dataset)
        summary["n_sequences"] += extra.as_dict()["n_sequences"]
        summary["audio_seconds"] += extra.audio_seconds
        summary["compute_seconds"] += extra.compute_seconds
        summary["real_speech"] = [f.name for f in files]
    settings = summary["settings"]
    log(f"sample {dataset}: {summary['n_sequences']} sequences ({summary['audio_seconds']:.0f} s of audio"
        + (f", incl. real speech {', '.join(summary['real_speech'])}" if summary.get("real_speech") else "")
        + f") with {settings['sampler']} {settings['steps']} steps in {summary['compute_seconds']:.1f} s -> {out} (dataset {dataset})")
    return summary


def sample_demo_heads(run_dir: Path, heads: list[str], out: Path, *, log: Callable[[str], None] = print) -> dict[str, Any] | None:
    """Sample the shared real speech with every head of a joint run into ``out`` (the audio encoded once
    per clip for all heads); None when there is no real speech to sample."""
    from fdtools.sample import load_run, sample_heads_to_store

    files = real_speech_files()
    if not files:
        return None
    first = load_run(run_dir, head=heads[0])
    reports = sample_heads_to_store([first.with_head(h) for h in heads], _speech_clips(files), out, overwrite=True)
    log(f"sample {run_dir.name} (every head, the audio encoded once per clip): "
        + ", ".join(f"{r.dataset} {len(r.sequences)} sequences" for r in reports) + f" -> {out}")
    return {"store": str(out), **{r.dataset: len(r.sequences) for r in reports}}
