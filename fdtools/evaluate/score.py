"""Scoring prediction stores (and constant baselines) against a ground-truth store, streamed.

One pass over the ground-truth members: each member's ground truth is read once and every
prediction source is scored against it (the run's predictions, controls, compared runs, baselines),
so memory holds one member's frames plus its K samples (or S conditions), whatever the split size.

Reductions follow :mod:`fdtools.metrics`: per-sequence terms are reduced per *replicate*
(a (condition, sample) pair in Test-B, a sample index in Test-A, where each member has its own
condition), and the headline value is the mean over replicates.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from fdtools.errors import StoreError
from fdtools.finite import require_finite
from fdtools.evaluate.protocol import GroundTruth, ProtocolSelection, gt_stride, load_ground_truth
from fdtools.evaluate.regions import RegionChoice
from fdtools.metrics import diversity, mean_over_replicates, rig, vertex

METRICS = {"vertex": ("MVE", "LVE", "FDD", "ABS_FDD"), "rig": ("MBE", "LBE", "FDD", "ABS_FDD")}
LIP_METRIC = {"vertex": "LVE", "rig": "LBE"}


class Scorer:
    """Per-sequence terms and their reduction for one data kind and region choice."""

    def __init__(self, kind: str, regions: RegionChoice, rig_fdd: str = rig.DEFAULT_RIG_FDD) -> None:
        self.kind, self.regions, self.rig_fdd = kind, regions, rig.check_formula(rig_fdd)
        self.module = vertex if kind == "vertex" else rig

    def terms(self, pred: np.ndarray, gt: GroundTruth) -> dict[str, float]:
        if self.kind == "vertex":
            return vertex.sequence_terms(pred, gt.frames, lip_vertices=self.regions.lips, upper_vertices=self.regions.upper,
                                         template=gt.template)
        return rig.sequence_terms(pred, gt.frames, mouth_channels=self.regions.lips, upper_channels=self.regions.upper,
                                  fdd_formula=self.rig_fdd)

    def values(self, terms: dict[str, float]) -> dict[str, float]:
        return self.module.sequence_values(terms)

    def reduce(self, rows: list[dict[str, float]]) -> dict[str, float]:
        return self.module.reduce_terms(rows)

    def diversity_regions(self) -> dict[str, np.ndarray | None]:
        out: dict[str, np.ndarray | None] = {"all": None, self.regions.lips_name: self.regions.lips}
        if self.regions.upper is not None:
            out[self.regions.upper_name or "upper_face"] = self.regions.upper
        return out


class PredictionStore:
    """A prediction store indexed by (source, condition) -> samples (the ``fdtools sample`` contract)."""

    def __init__(self, path: str | Path, dataset: str | None = None) -> None:
        from fdtools.store import open_store

        self.path = Path(path)
        store = open_store(self.path)
        if dataset is None:
            if len(store.datasets) != 1:
                raise StoreError(f"{self.path}: holds {len(store.datasets)} datasets ({', '.join(store.datasets)}); name the one to score")
            dataset = store.datasets[0]
        self.ds = store[dataset]
        self.index: dict[str, dict[str, dict[int, str]]] = defaultdict(lambda: defaultdict(dict))
        for name in self.ds.sequences:
            labels = self.ds.row(name)["labels"] or {}
            if not {"source", "condition", "sample"} <= set(labels):
                raise StoreError(f"{self.path}: sequence {name!r} lacks the prediction labels source/condition/sample "
                                 "(is this a store written by `fdtools sample`?)")
            self.index[str(labels["source"])][str(labels["condition"])][int(labels["sample"])] = name

    @property
    def fps(self) -> float:
        return self.ds.fps

    @property
    def num_samples(self) -> int:
        return max((len(samples) for conds in self.index.values() for samples in conds.values()), default=0)

    def check_compatible(self, gt_ds: Any) -> None:
        if self.ds.kind != gt_ds.kind or self.ds.n_channels != gt_ds.n_channels:
            raise StoreError(f"{self.path}: predictions are {self.ds.kind} data with {self.ds.n_channels} channels, "
                             f"the ground truth {gt_ds.name} is {gt_ds.kind} with {gt_ds.n_channels}")
        if gt_ds.kind == "rig" and self.ds.channel_names != gt_ds.channel_names:
            raise StoreError(f"{self.path}: prediction channel names differ from those of {gt_ds.name}")

    def samples(self, member: str, condition: str) -> list[np.ndarray]:
        found = self.index.get(member, {}).get(condition)
        if not found:
            have = sorted(self.index.get(member, {}))
            raise StoreError(f"{self.path}: no prediction for {member!r} under condition {condition!r}"
                             + (f" (conditions present: {', '.join(have)})" if have else " (source absent)"))
        frames = [self.ds.sequence(found[k]).frames for k in sorted(found)]
        for k, values in zip(sorted(found), frames):  # a NaN prediction is refused, not scored as "nan"
            require_finite(f"{self.path}/{self.ds.name}/{found[k]}: predicted frames", values)
        return frames


@dataclass
class ScoreResult:
    """Everything measured for one prediction source (a run, a control, a baseline)."""

    label: str
    metrics: dict[str, float]
    per_replicate: dict[str, dict[str, float]]
    per_condition: dict[str, dict[str, float]]
    rows: list[dict[str, Any]]
    sample_diversity: dict[str, dict[str, float]] = field(default_factory=dict)
    condition_diversity: float | None = None
    num_samples: int = 1


Observer = Callable[[GroundTruth, str, list[np.ndarray]], None]


def _cut(arrays: list[np.ndarray]) -> np.ndarray:
    n = min(len(a) for a in arrays)
    return np.stack([a[:n] for a in arrays])


def score_all(gt_ds: Any, selection: ProtocolSelection, scorer: Scorer, *, stores: dict[str, PredictionStore],
              baselines: dict[str, Callable[[GroundTruth], np.ndarray]], base_fps: float,
              observer: Observer | None = None, observe: str | None = None, progress: Callable[[], None] | None = None) -> dict[str, ScoreResult]:
    """Score every store and baseline over the selected members; ``observe``: the store whose samples ``observer`` sees."""
    for store in stores.values():
        store.check_compatible(gt_ds)
    strides = {label: gt_stride(gt_ds.fps, s.fps) for label, s in stores.items()}
    base_stride = gt_stride(gt_ds.fps, base_fps)
    rows: dict[str, list[dict[str, Any]]] = {label: [] for label in [*stores, *baselines]}
    sample_div: dict[str, dict[str, list[float]]] = {label: defaultdict(list) for label in stores}
    cond_div: dict[str, list[float]] = {label: [] for label in stores}
    n_samples: dict[str, int] = {}
    for member in selection.members:
        native = load_ground_truth(gt_ds, member, 1)

        def at(stride: int) -> GroundTruth:
            return GroundTruth(native.member, native.sequence, native.subject, native.sentence, native.frames[::stride], native.audio, native.template)

        for label, store in stores.items():
            gt = at(strides[label])
            firsts = []
            for cond in selection.conditions[member]:
                samples = store.samples(member, cond)
                n_samples[label] = max(n_samples.get(label, 0), len(samples))
                for k, pred in enumerate(samples):
                    terms = scorer.terms(pred, gt)
                    rows[label].append({"member": member, "sequence": gt.sequence, "subject": gt.subject, "condition": cond, "sample": k,
                                        "terms": terms})
                if len(samples) >= 2:
                    stack = _cut(samples)
                    for region, idx in scorer.diversity_regions().items():
                        sample_div[label][f"{region}:pairwise"].append(diversity.pairwise_distance(stack, scorer.kind, idx))
                        sample_div[label][f"{region}:spread"].append(diversity.spread(stack, scorer.kind, idx))
                firsts.append(samples[0])
                if observer is not None and label == observe:
                    observer(gt, cond, samples)
            if len(firsts) >= 2:
                cond_div[label].append(diversity.pairwise_distance(_cut(firsts), scorer.kind))
        gt = at(base_stride)
        for label, predict in baselines.items():
            prediction = predict(gt)
            require_finite(f"baseline {label} for {member}: predicted frames", prediction)
            rows[label].append({"member": member, "sequence": gt.sequence, "subject": gt.subject, "condition": "-", "sample": 0,
                                "terms": scorer.terms(prediction, gt)})
        if progress is not None:
            progress()
    results = {}
    for label, label_rows in rows.items():
        results[label] = _reduce(label, label_rows, scorer, selection.protocol)
        if label in stores:
            results[label].num_samples = n_samples.get(label, 1)
            results[label].sample_diversity = {k: float(np.mean(v)) for k, v in sample_div[label].items()}
            results[label].condition_diversity = float(np.mean(cond_div[label])) if cond_div[label] else None
    return results


def _reduce(label: str, rows: list[dict[str, Any]], scorer: Scorer, protocol: str) -> ScoreResult:
    groups: dict[tuple[str, int], list[dict[str, float]]] = defaultdict(list)
    for row in rows:
        cond = row["condition"] if protocol == "test-b" else "own"
        groups[(cond, row["sample"])].append(row["terms"])
        row["values"] = scorer.values(row["terms"])
    per_replicate = {f"{c}#{k}": scorer.reduce(g) for (c, k), g in sorted(groups.items())}
    by_condition: dict[str, dict[str, dict[str, float]]] = defaultdict(dict)
    for (c, k), _ in sorted(groups.items()):
        by_condition[c][str(k)] = per_replicate[f"{c}#{k}"]
    per_condition = {c: mean_over_replicates(v) for c, v in by_condition.items()}
    return ScoreResult(label, mean_over_replicates(per_replicate), per_replicate, per_condition, rows)
