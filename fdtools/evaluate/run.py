"""``evaluate_run``: sample a run's test split (or take a prediction store), score it, write the report.

Everything lands in ``OUT``: ``predictions.zarr`` (the sampled animation store), ``controls/``
(the mismatched-audio control's store), ``compare/`` (compared runs' stores), ``metrics.json``,
``metrics.md``, ``per_sequence.csv`` and the PNG plots.

Rows of the report: the run; each compared run; the control *mismatched audio* (the same run driven
by another test member's audio, cut or repeated to the right length: a model that ignores its audio
scores as well with it); and the baselines (vertex: the neutral template and the training mean
displacement added to it; rig: the training mean pose and zeros).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

import numpy as np

from fdtools._version import __version__
from fdtools.errors import ConfigError
from fdtools.evaluate import report
from fdtools.evaluate.plots import PlotCollector
from fdtools.evaluate.protocol import (GroundTruth, ProtocolSelection, iter_ground_truth, mismatched_audio, select_members,
                                       training_mean)
from fdtools.evaluate.regions import resolve_regions
from fdtools.evaluate.sampling import make_source, sample_predictions
from fdtools.evaluate.score import LIP_METRIC, PredictionStore, ScoreResult, Scorer, score_all
from fdtools.metrics.rig import DEFAULT_RIG_FDD, RIG_FDD_FORMULAS
from fdtools.train.checkpoint import atomic_write_text
from fdtools.train.data import resolve_split

RUN_LABEL = "run"
MISMATCHED = "mismatched_audio"
BASELINE_LABELS = {"neutral_template": "neutral template", "training_mean_displacement": "training mean displacement",
                   "training_mean_pose": "training mean pose", "zeros": "zeros"}

ProgressFactory = Callable[[str, int], Callable[[], None]]


def _no_progress(description: str, total: int) -> Callable[[], None]:
    return lambda: None


def _sources(ds: Any, selection: ProtocolSelection, stride: int, run: Any, *, audio_from: dict[str, str] | None = None) -> Iterator[Any]:
    """ClipSources for the selected members (lazy: one member's audio at a time), as long as the
    ground truth, or as the reference's test loop under ``sample.frame_count: reference``."""
    from fdtools.sample.engine import frames_for_test_clip

    rule = run.sample_defaults.get("frame_count", "duration")
    for gt in iter_ground_truth(ds, selection.members, stride):
        audio, provenance = gt.audio, {"store": str(ds.store.path), "dataset": ds.name, "sequence": gt.member}
        if audio_from is not None:
            donor = next(iter_ground_truth(ds, [audio_from[gt.member]], stride))
            audio = mismatched_audio(donor.audio, len(gt.audio))
            provenance["audio_from"] = donor.member
        n_frames = frames_for_test_clip(len(audio), ds.fps / stride, len(gt.frames), rule)
        yield make_source(gt.member, audio, n_frames=n_frames, subject=gt.subject, template=gt.template,
                          sentence=gt.sentence, provenance=provenance)


def _baselines(ds: Any, train_members: list[str]) -> dict[str, Callable[[GroundTruth], np.ndarray]]:
    mean = training_mean(ds, train_members).astype(np.float32)
    if ds.kind == "vertex":
        def template(gt: GroundTruth) -> np.ndarray:
            return np.repeat(gt.template.reshape(1, -1), len(gt.frames), axis=0)

        return {"neutral_template": template,
                "training_mean_displacement": lambda gt: template(gt) + mean[None]}
    return {"training_mean_pose": lambda gt: np.repeat(mean[None], len(gt.frames), axis=0),
            "zeros": lambda gt: np.zeros_like(gt.frames)}


def evaluate_run(run_dir: str | Path, store: str | Path, *, out: str | Path, split: str | None = None, protocol: str = "test-a",
                 pred: str | Path | None = None, num_samples: int = 1, sampler: str | None = None, steps: int | None = None,
                 seed: int | None = None, checkpoint: str | None = None, compare: Sequence[str | Path] = (),
                 regions: str = "default", controls: bool = True, dataset: str | None = None, head: str | None = None,
                 rig_fdd: str | None = None, progress: ProgressFactory = _no_progress) -> dict[str, Any]:
    """Evaluate ``run_dir`` on ``store`` and write the report into ``out``; returns the metrics.json document.

    ``rig_fdd``: rig FDD's formula (``summed``, the reference's, or ``channel_mean``); default the run
    pipeline's ``evaluate.rig_fdd``.

    ``head``: for a jointly trained run, the head (dataset) to score; it is sampled and scored as a
    single-dataset run.
    """
    from fdtools.sample import load_run
    from fdtools.sample.engine import SamplerSettings
    from fdtools.store import open_store
    from fdtools.train.checkpoint import read_metrics

    if num_samples < 1:
        raise ConfigError("--num-samples must be at least 1")
    started = time.perf_counter()
    out = Path(out)
    run = load_run(run_dir, checkpoint, head=head)
    meta = run.meta
    ds = open_store(store)[dataset or meta["dataset"]]
    if ds.kind != meta["kind"] or ds.n_channels != int(meta["n_channels"]):
        raise ConfigError(f"{ds.store.path}/{ds.name} ({ds.kind}, {ds.n_channels} channels) is not the data {run_dir} was trained on "
                          f"({meta['kind']}, {meta['n_channels']} channels)")
    selection = select_members(ds, meta["split"]["scheme"], split, protocol, run.train_subjects, meta["split"]["test"])
    choice = resolve_regions(ds.kind, regions, regions=ds.regions, channel_names=ds.channel_names, channel_groups=ds.channel_groups)
    rig_fdd = rig_fdd or (run.pipeline.get("evaluate") or {}).get("rig_fdd", DEFAULT_RIG_FDD)
    if rig_fdd not in RIG_FDD_FORMULAS:
        raise ConfigError(f"rig FDD formula must be one of {', '.join(RIG_FDD_FORMULAS)}, got {rig_fdd!r}")
    scorer = Scorer(ds.kind, choice, rig_fdd)
    stride = int(meta["frame_stride"])
    needs_sampling = pred is None or (controls and len(selection.members) >= 2) or bool(compare)
    settings = SamplerSettings.resolve(run, sampler, steps, None, seed) if needs_sampling else None
    out.mkdir(parents=True, exist_ok=True)  # only once the inputs are known to be usable

    def sample(target_run: Any, target: Path, audio_from: dict[str, str] | None, what: str) -> PredictionStore:
        sample_predictions(target_run, _sources(ds, selection, stride, target_run, audio_from=audio_from), target, conditions=selection.sampler_conditions,
                           num_samples=num_samples, sampler=settings.sampler, steps=settings.steps, seed=settings.seed,
                           on_clip=progress(what, len(selection.members)))
        return PredictionStore(target)

    stores: dict[str, PredictionStore] = {}
    if pred is not None:
        stores[RUN_LABEL] = PredictionStore(pred)
        first = stores[RUN_LABEL].ds.sequences[0]
        recorded = stores[RUN_LABEL].ds.row(first)["notes"].get("sampling") or {}
        sampling = {**{k: recorded.get(k) for k in ("sampler", "steps", "eta", "seed")}, "num_samples": stores[RUN_LABEL].num_samples,
                    "api": "prediction store given with --pred"}
    else:
        sampling = {**settings.as_dict(run), "num_samples": num_samples, "api": "fdtools.sample.sample_to_store"}
        stores[RUN_LABEL] = sample(run, out / "predictions.zarr", None, "sampling")
    control_note = None
    if controls and len(selection.members) >= 2:
        members = selection.members
        donors = {m: members[(i + 1) % len(members)] for i, m in enumerate(members)}
        stores[MISMATCHED] = sample(run, out / "controls" / "mismatched_audio.zarr", donors, "sampling (mismatched audio)")
    elif controls:
        control_note = "mismatched-audio control skipped: it needs at least two test members"
    compared: dict[str, str] = {}
    for i, other in enumerate(compare):
        other_run = load_run(other, checkpoint)
        label = f"compare:{Path(other).name or i}"
        if label in compared or label == RUN_LABEL:
            label = f"{label}#{i}"
        compared[label] = str(other)
        stores[label] = sample(other_run, out / "compare" / f"{i}-{Path(other).name}.zarr", None, f"sampling {Path(other).name}")
    train_members = resolve_split(ds, meta["split"]["scheme"], meta["split"]["train"])
    baselines = _baselines(ds, train_members)
    collector = PlotCollector(ds.kind, choice.lips, ds.channel_names)
    results = score_all(ds, selection, scorer, stores=stores, baselines=baselines, base_fps=run.fps, observer=collector,
                        observe=RUN_LABEL, progress=progress("scoring", len(selection.members)))
    run_name = Path(run_dir).resolve().name
    plots = collector.write(out, faces=ds.faces, template=next(iter_ground_truth(ds, selection.members[:1], stride)).template,
                            fps=run.fps, metrics_jsonl=read_metrics(run_dir), title=run_name)
    base_units = ds.units
    document: dict[str, Any] = {
        "fdtools_version": __version__, "run": str(run_dir), "checkpoint": str(run.path), "store": str(ds.store.path), "dataset": ds.name,
        "kind": ds.kind, "protocol": protocol, "lip_metric": LIP_METRIC[ds.kind],
        "split": {"scheme": selection.scheme, "name": selection.split, "scored": len(selection.members), "members": selection.members,
                  "skipped": selection.skipped, "conditions": sorted({c for cs in selection.conditions.values() for c in cs})},
        "regions": choice.describe(), "units": base_units, "normalization": ds.normalization,
        "definitions": report.definitions(ds.kind, base_units),
        **({"rig_fdd": {"formula": rig_fdd, "definition": report.RIG_FDD_DEFINITIONS[rig_fdd]}} if ds.kind == "rig" else {}),
        "sampling": {**sampling, "prediction_store": str(stores[RUN_LABEL].path)},
        "dataset_matches_run": ds.fingerprint == meta.get("dataset_fingerprint"),
        **report.result_document(results[RUN_LABEL], ds.kind, base_units),
        "controls": {MISMATCHED: report.result_document(results[MISMATCHED], ds.kind, base_units)} if MISMATCHED in results else {},
        "baselines": {k: report.result_document(results[k], ds.kind, base_units) for k in baselines},
        "compare": {label: {"run": compared[label], **report.result_document(results[label], ds.kind, base_units)} for label in compared},
        "plots": plots,
    }
    if control_note:
        document["controls_note"] = control_note
    rows: list[tuple[str, ScoreResult]] = [(f"{run_name} (this run)", results[RUN_LABEL])]
    rows += [(f"{Path(compared[label]).name} (compared)", results[label]) for label in compared]
    if MISMATCHED in results:
        rows.append(("mismatched audio (control)", results[MISMATCHED]))
    rows += [(f"{BASELINE_LABELS[k]} (baseline)", results[k]) for k in baselines]
    document["files"] = {name: str(out / name) for name in ("metrics.json", "metrics.md", "per_sequence.csv")}
    document["seconds"] = round(time.perf_counter() - started, 1)
    report.write_per_sequence(out / "per_sequence.csv", rows, ds.kind)
    document["table"] = report.write_markdown(out / "metrics.md", document, rows, results[RUN_LABEL], ds.kind)
    report.write_json(out / "metrics.json", {k: v for k, v in document.items() if k != "table"})
    return document


def lip_error_summary(document: dict[str, Any]) -> dict[str, Any]:
    """The lip error of the run, its control and its baselines, and the run's margin below each (1 - run / other)."""
    metric = document["lip_metric"]
    value = document["metrics"][metric]["value"]
    others = {**{f"{k}_baseline": v["metrics"][metric]["value"] for k, v in document["baselines"].items()},
              **{f"{k}_control": v["metrics"][metric]["value"] for k, v in document["controls"].items()}}
    return {"metric": metric, "value": value, "units": document["metrics"][metric]["units"], **others,
            "margins": {k: 1 - value / v if v else None for k, v in others.items()}}


def evaluate_heads(run_dir: str | Path, store: str | Path, *, out: str | Path, heads: Sequence[str] | None = None,
                   checkpoint: str | None = None, **options: Any) -> dict[str, Any]:
    """Evaluate every head of a jointly trained run (or ``heads``) on its own dataset and protocol.

    Each head is scored exactly as a single-dataset run by :func:`evaluate_run`, into ``OUT/<head>/``;
    ``OUT/metrics.json`` and ``OUT/metrics.md`` list each head's lip error with its baselines and
    link the head's own report. ``options`` go to :func:`evaluate_run` (not ``pred``, ``compare`` or
    ``dataset``: those name one head's data, so use ``head=`` for them).
    """
    from fdtools.sample.run import run_heads

    for single_only in ("pred", "compare", "dataset", "head"):
        if options.get(single_only):
            raise ConfigError(f"{single_only.replace('_', '-')} applies to one head of a joint run; evaluate that head alone with --head NAME")
        options.pop(single_only, None)
    known = run_heads(run_dir, checkpoint)
    if not known:
        raise ConfigError(f"{run_dir}: not a joint run (it has no heads); evaluate it without --all-heads")
    chosen = list(heads or known)
    unknown = [h for h in chosen if h not in known]
    if unknown:
        raise ConfigError(f"{run_dir}: no head {', '.join(unknown)} (heads: {', '.join(known)})")
    started = time.perf_counter()
    out = Path(out)
    documents = {head: evaluate_run(run_dir, store, out=out / head, checkpoint=checkpoint, head=head, **options) for head in chosen}
    summary: dict[str, Any] = {
        "fdtools_version": __version__, "run": str(run_dir), "store": str(store), "heads": {},
        "seconds": round(time.perf_counter() - started, 1),
    }
    lines = [f"# Evaluation of the joint run {run_dir}", "", "Each head is scored on its own dataset's protocol; its full report is linked.", "",
             "| head | dataset | kind | protocol | lip metric | value | baselines | report |", "|---|---|---|---|---|---|---|---|"]
    for head, document in documents.items():
        lip = lip_error_summary(document)
        summary["heads"][head] = {"dataset": document["dataset"], "kind": document["kind"], "protocol": document["protocol"], **lip,
                                  "metrics": str(out / head / "metrics.json"), "report": str(out / head / "metrics.md")}
        baselines = ", ".join(f"{k.removesuffix('_baseline')} {v:.4g}" for k, v in lip.items() if k.endswith("_baseline"))
        lines.append(f"| {head} | {document['dataset']} | {document['kind']} | {document['protocol']} | {lip['metric']} | {lip['value']:.4g} "
                     f"| {baselines} | [{head}/metrics.md]({head}/metrics.md) |")
    table = "\n".join(lines) + "\n"
    atomic_write_text(out / "metrics.md", table)
    report.write_json(out / "metrics.json", summary)
    summary["files"] = {"metrics.json": str(out / "metrics.json"), "metrics.md": str(out / "metrics.md")}
    summary["table"] = table
    summary["documents"] = documents
    return summary
