"""Predictions as an fdtools store: what ``fdtools sample`` writes and everything downstream reads.

The output is an ordinary store (format v1): one dataset of the run's kind, with the run's channel
names and groups (rig) or templates, faces and regions (vertex), and one sequence per (clip,
condition, sample) named ``<clip>@<condition>#<k>``. Each sequence keeps its audio and, in
``notes["sampling"]``, how it was made: run, checkpoint and its sha256, config hash, sampler, steps,
eta, seed, condition, sample index, fdtools version and the clip's source. Ground truth and
predictions are thus read, retargeted, exported, scored and previewed the same way.

Writing is atomic (the store's own writer): an interrupted or failed sampling leaves an existing
store as it was. ``append`` rewrites the dataset with the new sequences added; names must not repeat.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fdtools._version import __version__
from fdtools.errors import ConfigError, StoreError
from fdtools.formats.base import DatasetDescription, RegionSet, SourceSequence
from fdtools.sample.engine import (BatchItems, FrontCache, SamplerSettings, check_audio, clip_audio_end, common_window_seconds,
                                  frames_for_audio, iter_clip, resolve_precision, sample_items)
from fdtools.sample.sources import ClipSource

if TYPE_CHECKING:
    from fdtools.rigs.blinks import UpperFace
    from fdtools.sample.run import Run

MEMORY_BUDGET_BYTES = 64 << 20  # results held per batch; longer clips are written window by window
SAMPLED_FORMAT = "fdtools-sample"


@dataclass
class SampleReport:
    """What a sampling call wrote."""

    store: Path
    dataset: str
    settings: dict[str, Any]
    sequences: list[dict[str, Any]] = field(default_factory=list)
    audio_seconds: float = 0.0
    compute_seconds: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return {"store": str(self.store), "dataset": self.dataset, "settings": self.settings, "sequences": self.sequences,
                "n_sequences": len(self.sequences), "audio_seconds": round(self.audio_seconds, 3),
                "compute_seconds": round(self.compute_seconds, 3),
                "seconds_per_audio_second": round(self.compute_seconds / self.audio_seconds, 4) if self.audio_seconds else None}


def resolve_conditions(run: "Run", conditions: str | list[str] | None, source: ClipSource) -> list[str]:
    """``None``: the run's default subject; ``"own"``: the clip's own subject (Test-A); ``"all"``: every
    training subject (Test-B); or an explicit list."""
    if conditions is None:
        return [run.default_subject]
    if conditions == "all":
        return run.train_subjects
    if conditions == "own":
        if source.subject is None:
            raise ConfigError(f"{source.name}: has no subject of its own to condition on")
        return [run.check_subject(source.subject)]
    if isinstance(conditions, str):
        return [run.check_subject(conditions)]
    return [run.check_subject(s) for s in conditions]


def describe_predictions(run: "Run") -> DatasetDescription:
    """The dataset description of a prediction store (templates are added as sequences need them)."""
    meta = run.meta
    if run.kind == "vertex":
        regions = {name: RegionSet(indices=idx, source=f"run {run.run_dir}") for name, idx in run.regions.items()}
        return DatasetDescription(kind="vertex", fps=run.fps, units=run.units, source_format=SAMPLED_FORMAT,
                                  n_vertices=run.n_channels // 3, faces=run.faces, topology_id=run.topology_id,
                                  templates={}, regions=regions, extra={"predictions_of": _run_info(run)})
    return DatasetDescription(kind="rig", fps=run.fps, units=run.units, source_format=SAMPLED_FORMAT,
                              channel_names=list(run.channel_names or [f"channel_{i}" for i in range(run.n_channels)]),
                              channel_groups=run.channel_groups, normalization=dict(meta.get("normalization_recipe") or {"recipe": "none"}),
                              extra={"predictions_of": _run_info(run)})


def _run_info(run: "Run") -> dict[str, Any]:
    return {"run": str(run.run_dir.resolve()), "checkpoint": run.path.name, "checkpoint_sha256": run.checkpoint_sha256,
            "config_hash": run.config_hash, "dataset": run.dataset, "store": run.meta.get("store_path")}


def _existing_dataset(out: Path, name: str):
    if not (out / "zarr.json").is_file():
        return None
    from fdtools.store import open_store

    store = open_store(out)
    return store[name] if name in store.datasets else None


def _refuse_append_losing(existing: Any) -> None:
    """Appending rewrites the dataset from its sequences; what hangs on them (splits, cached features) would be lost."""
    kept = [f"split scheme(s) {', '.join(sorted(existing.splits))}" if existing.splits else "",
            f"cached features {', '.join(existing.feature_keys)}" if existing.feature_keys else ""]
    kept = [k for k in kept if k]
    if kept:
        raise StoreError(f"{existing.store.path}/{existing.name}: has {' and '.join(kept)}, which --append would drop; "
                         "sample into another --dataset or store, or --overwrite it")


def _copy_existing(writer: Any, existing: Any, desc: DatasetDescription) -> None:
    """Re-add every sequence of ``existing`` (``append``), one sequence in memory at a time."""
    if existing.kind != desc.kind or existing.n_channels != desc.n_channels:
        raise StoreError(f"{existing.store.path}/{existing.name}: holds {existing.kind} data with {existing.n_channels} channels; "
                         f"this run writes {desc.kind} data with {desc.n_channels}")
    desc.templates.update(existing.templates)
    for name in existing.sequences:
        row, seq = existing.row(name), existing.sequence(name)
        writer.add(SourceSequence(name=name, subject=row["subject"], frames=seq.frames, fps=row["fps"], source_file=row["source_file"],
                                  source_sha256=row["source_sha256"], sentence=row["sentence"] or None, audio=seq.audio,
                                  audio_source_rate=row["audio_source_rate"] or None, audio_file=row["audio_file"] or None,
                                  labels=dict(row["labels"] or {}), notes=dict(row["notes"] or {})))


def sample_to_store(run: "Run", sources: Iterable[ClipSource], out: str | Path, *, conditions: str | list[str] | None = None,
                    num_samples: int = 1, sampler: str | None = None, steps: int | None = None, eta: float | None = None,
                    seed: int | None = None, template: np.ndarray | None = None, template_name: str = "template",
                    overwrite: bool = False, append: bool = False, dataset: str | None = None,
                    window_seconds: float | None = None, context_seconds: float | None = None, precision: str | None = None,
                    memory_budget: int = MEMORY_BUDGET_BYTES, on_clip: Callable[[ClipSource], None] | None = None,
                    upper_face: "UpperFace | None" = None) -> SampleReport:
    """Sample every clip of ``sources`` under ``conditions`` (see :func:`resolve_conditions`) into store ``out``.

    ``template`` (with ``template_name``) is the face to animate for clips without one of their own.
    ``on_clip`` is called after each clip (progress bars). ``upper_face`` (rig runs with ARKit names)
    adds blinks and eye darts where the model leaves the eyes still (:mod:`fdtools.rigs.blinks`).
    """
    return sample_heads_to_store([run], sources, out, conditions=conditions, num_samples=num_samples, sampler=sampler, steps=steps,
                                 eta=eta, seed=seed, template=template, template_name=template_name, overwrite=overwrite, append=append,
                                 datasets=[dataset] if dataset else None, window_seconds=window_seconds, context_seconds=context_seconds,
                                 precision=precision, memory_budget=memory_budget, on_clip=on_clip, upper_faces=[upper_face])[0]


@dataclass
class _Target:
    """One output dataset: a run (a head of a joint model) and where its sequences go."""

    run: "Run"
    settings: SamplerSettings
    precision: str
    explicit: np.ndarray | None
    desc: DatasetDescription
    existing: Any
    report: SampleReport
    upper_face: "UpperFace | None" = None


def sample_heads_to_store(runs: list["Run"], sources: Iterable[ClipSource], out: str | Path, *, datasets: list[str] | None = None,
                          conditions: str | list[str] | None = None, num_samples: int = 1, sampler: str | None = None,
                          steps: int | None = None, eta: float | None = None, seed: int | None = None, template: np.ndarray | None = None,
                          template_name: str = "template", overwrite: bool = False, append: bool = False,
                          window_seconds: float | None = None, context_seconds: float | None = None, precision: str | None = None,
                          memory_budget: int = MEMORY_BUDGET_BYTES, on_clip: Callable[[ClipSource], None] | None = None,
                          upper_faces: "list[UpperFace | None] | None" = None) -> list[SampleReport]:
    """:func:`sample_to_store` for several runs at once, typically every head of a joint model
    (``fdtools sample --all-heads``): each run writes its own dataset (``datasets``, default each
    run's), clip by clip, and the audio encoder runs once per clip window for all of them
    (:class:`~fdtools.sample.engine.FrontCache`; windows are a whole number of noise blocks at every
    head's frame rate, :func:`~fdtools.sample.engine.common_window_seconds`). ``upper_faces`` gives
    each run its :class:`~fdtools.rigs.blinks.UpperFace` (or None). When sampling fails, no dataset is
    committed.
    """
    from contextlib import ExitStack

    from fdtools.store.writer import DatasetWriter

    out = Path(out)
    names = list(datasets or [r.dataset for r in runs])
    if len(names) != len(runs) or len(set(names)) != len(names):
        raise ConfigError(f"each run needs its own output dataset, got {names} for {len(runs)} run(s)")
    if overwrite and append:
        raise ConfigError("choose one of --overwrite and --append")
    faces = list(upper_faces) if upper_faces is not None else [None] * len(runs)
    if len(faces) != len(runs):
        raise ConfigError(f"{len(faces)} upper-face settings for {len(runs)} run(s)")
    targets = []
    for run, name, face in zip(runs, names, faces):
        existing = _existing_dataset(out, name)
        if existing is not None and not (overwrite or append):
            raise StoreError(f"{out}: already holds dataset {name!r} (use --overwrite to replace it or --append to add to it)")
        if append and existing is not None:
            _refuse_append_losing(existing)
        settings = SamplerSettings.resolve(run, sampler, steps, eta, seed)
        resolved = resolve_precision(run, precision)
        explicit = run.check_template(template, template_name) if template is not None else None
        report_settings = {**settings.as_dict(run), "precision": resolved, **({"blinks": face.settings()} if face is not None else {})}
        targets.append(_Target(run, settings, resolved, explicit, describe_predictions(run), existing,
                               SampleReport(store=out, dataset=name, settings=report_settings), face))
    if len(runs) > 1:  # windows that span the same audio at every head's frame rate share its encoding
        window_seconds = common_window_seconds(runs, window_seconds) or window_seconds
    with ExitStack() as stack:
        writers = []
        for t in targets:
            provenance = {"predictions_of": _run_info(t.run), "sampler": t.report.settings}
            writer = stack.enter_context(DatasetWriter(out, t.report.dataset, t.desc, provenance=provenance, overwrite=t.existing is not None))
            if append and t.existing is not None:
                _copy_existing(writer, t.existing, t.desc)
            writers.append(writer)
        for source in sources:
            audio = check_audio(source.audio, source.provenance.get("audio_file") or source.name)
            frames = [source.frames_at(t.run.fps) or frames_for_audio(audio.size, t.run.fps, t.run.sample_defaults.get("frame_count", "duration"))
                      for t in targets]
            audio_sha = hashlib.sha256(audio.tobytes()).hexdigest()
            cache = FrontCache(end=max(clip_audio_end(t.run, n) for t, n in zip(targets, frames)))
            for t, writer, n_frames in zip(targets, writers, frames):
                started = time.perf_counter()
                _sample_source(t, writer, source, audio, audio_sha, n_frames, resolve_conditions(t.run, conditions, source), num_samples,
                               template_name, window_seconds, context_seconds, memory_budget, cache)
                t.report.compute_seconds += time.perf_counter() - started
                t.report.audio_seconds += source.audio.size / 16_000
            if on_clip is not None:
                on_clip(source)
        if not targets[0].report.sequences:
            raise ConfigError("nothing to sample: no audio clips were given")
    return [t.report for t in targets]


def _face(run: "Run", source: ClipSource, condition: str, explicit: np.ndarray | None, template_name: str) -> tuple[str, np.ndarray | None]:
    """(subject name of the animated face, its template) for one condition of one clip."""
    if source.template is not None:
        return source.subject or source.name, run.check_template(source.template, f"{source.name}: template")
    if explicit is not None:
        return template_name, explicit
    if run.kind == "vertex":
        stored = run.templates.get(condition)
        return condition, run.check_template(stored, f"template of {condition}") if stored is not None else None
    return source.subject or condition, None


def _sample_source(target: _Target, writer: Any, source: ClipSource, audio: np.ndarray, audio_sha: str, n_frames: int, conds: list[str], num_samples: int,
                   template_name: str, window_seconds: float | None, context_seconds: float | None, memory_budget: int,
                   cache: FrontCache) -> None:
    run, settings, precision, desc = target.run, target.settings, target.precision, target.desc
    jobs = []  # (condition, face subject, template, k, seed)
    for c, cond in enumerate(conds):
        face, tmpl = _face(run, source, cond, target.explicit, template_name)
        if tmpl is not None:
            desc.templates.setdefault(face, tmpl.reshape(-1, 3))
        jobs.extend((cond, face, tmpl, k, settings.item_seed(c, k, num_samples)) for k in range(num_samples))
    per_item = n_frames * run.n_channels * 4
    group = max(1, memory_budget // max(1, per_item))
    for first in range(0, len(jobs), group):
        batch = jobs[first:first + group]
        items = BatchItems(subjects=[job[0] for job in batch], templates=[job[2] for job in batch], seeds=[job[4] for job in batch])
        windowing = dict(window_seconds=window_seconds, context_seconds=context_seconds, precision=precision, cache=cache)
        sequences = [_sequence(run, source, audio, audio_sha, cond, face, k, seed, settings, precision) for cond, face, _, k, seed in batch]
        face = target.upper_face
        if len(batch) == 1 and per_item > memory_budget:  # one long clip: frames go to the store window by window
            name = sequences[0].name
            chunks = iter_clip(run, audio, items, settings, n_frames=n_frames, pieces=True, **windowing)
            writer.add_streamed(sequences[0], (face.apply(name, frames[0], start, n_frames) if face is not None else frames[0]
                                               for start, frames in chunks))
        else:
            held = sample_items(run, audio, items, settings, n_frames=n_frames, **windowing)
            for seq, frames in zip(sequences, held):
                seq.frames = face.apply(seq.name, frames) if face is not None else frames
                writer.add(seq)
        for seq in sequences:
            target.report.sequences.append({"name": seq.name, "source": source.name, "condition": seq.labels["condition"],
                                            "sample": seq.labels["sample"], "subject": seq.subject, "frames": n_frames})


def _sequence(run: "Run", source: ClipSource, audio: np.ndarray, audio_sha: str, condition: str, face: str, k: int, seed: int,
              settings: SamplerSettings, precision: str) -> SourceSequence:
    sampling = {**_run_info(run), **settings.as_dict(run), "precision": precision, "seed": seed, "base_seed": settings.seed,
                "condition": condition, "sample_index": k, "fdtools_version": __version__, "source": dict(source.provenance) or {"name": source.name}}
    return SourceSequence(
        name=f"{source.name}@{condition}#{k}", subject=face, frames=np.zeros((0, run.n_channels), np.float32), fps=run.fps,
        source_file=str(source.provenance.get("audio_file") or "/".join(str(source.provenance.get(k_)) for k_ in ("store", "dataset", "sequence")
                                                                         if source.provenance.get(k_)) or source.name),
        source_sha256=audio_sha, sentence=source.sentence or source.name, audio=audio,
        audio_source_rate=source.provenance.get("audio_source_rate"), audio_file=source.provenance.get("audio_file"),
        labels={**source.labels, "condition": condition, "sample": k, "source": source.name}, notes={"sampling": sampling})
