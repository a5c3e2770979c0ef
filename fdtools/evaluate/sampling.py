"""Sampling predictions into an animation store, through ``fdtools sample``'s code path.

Evaluation always scores a prediction store (the same store format as the ground truth) against the
ground-truth store. Predictions come from :func:`fdtools.sample.sample_to_store` (the API in
``fdtools.sample``); while that API is not available in this checkout, :func:`_stopgap_sample_to_store`
writes a store following the same contract with :func:`fdtools.sample.generate`:

* one dataset; one sequence per (source, condition, sample k) named ``f"{source}@{condition}#{k}"``;
* ``subject`` = the face animated (the source's subject), ``labels`` = {condition, sample, source};
* ``notes["sampling"]`` = run, checkpoint, sampler, steps, seed, condition, sample index, source provenance.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from fdtools.errors import ConfigError, StoreError


@dataclass
class _StopgapClipSource:
    """The fields of ``fdtools.sample.ClipSource`` that evaluation uses."""

    name: str
    audio: np.ndarray
    n_frames: int | None = None
    subject: str | None = None
    template: np.ndarray | None = None
    sentence: str | None = None
    provenance: dict[str, Any] = field(default_factory=dict)


def sampling_api() -> tuple[Any, Callable[..., Any], Callable[..., Any], str]:
    """(ClipSource, sample_to_store, load_run, which): the sample package's API, or the stopgap."""
    try:
        from fdtools.sample import ClipSource, load_run, sample_to_store

        return ClipSource, sample_to_store, load_run, "fdtools.sample.sample_to_store"
    except ImportError:
        from fdtools.sample import load_run as old_load_run

        def load_run(run_dir, checkpoint=None, device="cpu"):
            return old_load_run(run_dir, checkpoint or "best", device)

        return _StopgapClipSource, _stopgap_sample_to_store, load_run, "stopgap (fdtools.sample.generate)"


def make_source(name: str, audio: np.ndarray, *, n_frames: int, subject: str, template: np.ndarray | None,
                sentence: str | None, provenance: dict[str, Any]) -> Any:
    clip_source = sampling_api()[0]
    return clip_source(name=name, audio=np.asarray(audio, np.float32), n_frames=int(n_frames), subject=subject,
                       template=template, sentence=sentence, provenance=provenance)


def _file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _stopgap_sample_to_store(run: Any, sources: Iterable[Any], out: Path, *, conditions: Any = "own", num_samples: int = 1,
                             sampler: str | None = None, steps: int | None = None, seed: int | None = None,
                             overwrite: bool = False, dataset: str | None = None, progress: Callable[[], None] | None = None,
                             reference: Any = None, **_: Any) -> dict[str, Any]:
    """Write predictions of every source under its conditions; ``reference``: the GT dataset (faces, regions)."""
    from fdtools._version import __version__
    from fdtools.formats.base import DatasetDescription, RegionSet, SourceSequence
    from fdtools.sample import generate
    from fdtools.store.writer import DatasetWriter

    meta = run.meta
    kind = meta["kind"]
    name = dataset or meta["dataset"]
    sample_cfg = run.checkpoint["pipeline"].get("sample", {})
    sampler = sampler or sample_cfg.get("scheduler", "ddpm")
    steps = steps if steps is not None else sample_cfg.get("steps")
    seed = int(seed if seed is not None else sample_cfg.get("seed", 0))
    templates = {k: np.asarray(v, np.float32) for k, v in (reference.templates if reference is not None else {}).items()}
    if kind == "vertex":
        for subject, tmpl in meta.get("templates", {}).items():
            templates.setdefault(subject, np.asarray(tmpl, np.float32).reshape(-1, 3))
        desc = DatasetDescription(kind="vertex", fps=run.fps, units=meta["units"], source_format="fdtools-sample",
                                  normalization=meta.get("normalization_recipe") or {"recipe": "none"}, n_vertices=int(meta["n_vertices"]),
                                  faces=None if reference is None else reference.faces, topology_id=meta.get("topology_id"), templates=templates,
                                  regions={k: RegionSet(np.asarray(v, np.int64), source="run") for k, v in meta.get("regions", {}).items()})
    else:
        desc = DatasetDescription(kind="rig", fps=run.fps, units=meta["units"], source_format="fdtools-sample",
                                  channel_names=list(meta["channel_names"]), channel_groups=dict(meta.get("channel_groups") or {}))
    ckpt_sha = _file_sha256(Path(run.path))
    written = 0
    with DatasetWriter(out, name, desc, provenance={"sampled_from": str(run.path)}, overwrite=overwrite) as writer:
        for source in sources:
            if conditions == "own":
                conds = [source.subject]
            elif conditions == "all":
                conds = list(run.train_subjects)
            elif conditions is None:
                conds = [meta.get("unseen_subject") or run.train_subjects[0]]
            else:
                conds = list(conditions)
            for cond in conds:
                if cond not in run.train_subjects:
                    raise ConfigError(f"{source.name}: condition {cond!r} is not a training subject of {run.path}")
                for k in range(num_samples):
                    frames = generate(run, source.audio, n_frames=source.n_frames, subject=cond, template=source.template,
                                      scheduler=sampler, steps=steps, seed=seed + k)
                    notes = {"sampling": {"run": str(Path(run.path).parent), "checkpoint": Path(run.path).name, "checkpoint_sha256": ckpt_sha,
                                          "sampler": sampler, "steps": steps, "seed": seed + k, "condition": cond, "sample_index": k,
                                          "fdtools_version": __version__, "source": dict(source.provenance)}}
                    writer.add(SourceSequence(name=f"{source.name}@{cond}#{k}", subject=source.subject or cond, frames=frames, fps=run.fps,
                                              source_file="", source_sha256="", sentence=source.sentence or source.name, audio=source.audio,
                                              labels={"condition": cond, "sample": k, "source": source.name}), notes=notes)
                    written += 1
                    if progress is not None:
                        progress()
    if not written:
        raise StoreError(f"{out}: no prediction written")
    return {"store": str(out), "dataset": name, "sequences": written}


def sample_predictions(run: Any, sources: list[Any], out: Path, *, conditions: Any, num_samples: int, sampler: str | None,
                       steps: int | None, seed: int | None, reference: Any, progress: Callable[[], None] | None = None) -> str:
    """Sample ``sources`` into prediction store ``out`` (replacing it); returns which API did it."""
    _, sample_to_store, _, which = sampling_api()
    options: dict[str, Any] = {"conditions": conditions, "num_samples": num_samples, "sampler": sampler, "steps": steps,
                               "seed": seed, "overwrite": True}
    if sample_to_store is _stopgap_sample_to_store:
        options.update(reference=reference, progress=progress)
    sample_to_store(run, sources, Path(out), **options)
    return which
