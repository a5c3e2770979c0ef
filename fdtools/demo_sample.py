"""The sampling half of ``fdtools demo``: animation for the held-out test audio and for real speech.

Each demo run samples its test split (every test sequence under its own subject when the run saw
that subject, else the run's default) and the real recordings in ``../shared/data/audio`` when that
folder is present, into one animation store, ``DEMO/predictions.zarr``, a dataset per run.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable


def sample_demo_run(run_dir: Path, store: Path, dataset: str, out: Path, *, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Sample the run's test split and the shared real speech into ``out``; returns the report summary."""
    from fdtools import open_store
    from fdtools.sample import ClipSource, find_audio_files, load_run, sample_to_store
    from fdtools.splits import member_name
    from fdtools.synth.face_model import shared_data_dir

    run = load_run(run_dir)
    ds = open_store(store)[dataset]
    split = run.meta["split"]
    names = list(dict.fromkeys(member_name(m) for m in ds.splits[split["scheme"]][split["test"]]))
    seen = all(ds.row(n)["subject"] in run.train_subjects for n in names)
    report = sample_to_store(run, [ClipSource.from_store_sequence(ds, n) for n in names], out, conditions="own" if seen else None,
                             overwrite=True, dataset=dataset)
    summary = report.as_dict()
    shared = shared_data_dir()
    speech = shared / "audio" if shared is not None else None
    if speech is not None and speech.is_dir():
        files = find_audio_files(speech)
        extra = sample_to_store(run, [ClipSource.from_file(f, name=f"speech_{f.stem}") for f in files], out, append=True, dataset=dataset)
        summary["n_sequences"] += extra.as_dict()["n_sequences"]
        summary["audio_seconds"] += extra.audio_seconds
        summary["compute_seconds"] += extra.compute_seconds
        summary["real_speech"] = [f.name for f in files]
    settings = summary["settings"]
    log(f"sample {dataset}: {summary['n_sequences']} sequences ({summary['audio_seconds']:.0f} s of audio"
        + (f", incl. real speech {', '.join(summary['real_speech'])}" if summary.get("real_speech") else "")
        + f") with {settings['sampler']} {settings['steps']} steps in {summary['compute_seconds']:.1f} s -> {out} (dataset {dataset})")
    return summary
