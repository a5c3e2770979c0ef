"""Objective metrics for rig / blendshape animation (FaceDiffuser blendshape evaluation).

Every list-level function takes lists of sequences ``(T, C)`` (prediction and ground truth pairwise,
cut to the shorter length). Reductions, as the reference implements them:

* **MBE** = mean over sequences of (mean over frames of ||pred_t - gt_t||_2 over all channels)
  (sequence-weighted, unlike the frame-weighted vertex MVE)
* **LBE** = the same over the mouth channels only: a mean per-frame L2 norm (not the vertex LVE's
  max of squares)
* **FDD** = mean over sequences of (s_gt - s_pred); ``abs_fdd`` uses |.|. Two activities ``s`` are
  offered (:data:`RIG_FDD_FORMULAS`):

  - ``summed`` (the reference's ``compute_objective_metrics_blendshape.py``): the std over time of
    the *sum* over upper-face channels of the squared raw value, i.e. the vertex formula with the
    upper-face channels taken as the coordinates of one point;
  - ``channel_mean`` (fdtools): the mean over upper-face channels of each channel's std over time
    of its squared value, i.e. each channel taken as its own point. It does not grow with the
    channel count and ignores co-activation between channels.

  The two coincide for one channel only.

:func:`sequence_terms` / :func:`reduce_terms` compute the same one sequence at a time.
Values are in the stored channel units (e.g. ARKit weights in [0, 1]).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from fdtools.metrics.fdd import reduce_fdd, sequence_fdd

RIG_FDD_FORMULAS = ("summed", "channel_mean")
DEFAULT_RIG_FDD = "channel_mean"


def _pair(pred: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p, g = np.asarray(pred, np.float64), np.asarray(gt, np.float64)
    if p.ndim != 2 or g.ndim != 2 or p.shape[1] != g.shape[1]:
        raise ValueError(f"expected (T, C) arrays with equal C, got {p.shape} and {g.shape}")
    n = min(len(p), len(g))
    return p[:n], g[:n]


def _pairs(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray]]:
    if len(preds) != len(gts) or not preds:
        raise ValueError(f"need equally many predictions and ground truths (got {len(preds)} and {len(gts)})")
    return [_pair(p, g) for p, g in zip(preds, gts)]


def _channels(channels: np.ndarray | None, n: int) -> np.ndarray:
    if channels is None:
        return np.arange(n)
    idx = np.asarray(channels, dtype=np.int64)
    if idx.size == 0:
        raise ValueError("the channel group is empty")
    return idx


def _mean_frame_l2(p: np.ndarray, g: np.ndarray, idx: np.ndarray) -> float:
    return float(np.linalg.norm(p[:, idx] - g[:, idx], axis=1).mean())


def check_formula(formula: str) -> str:
    if formula not in RIG_FDD_FORMULAS:
        raise ValueError(f"rig FDD formula must be one of {', '.join(RIG_FDD_FORMULAS)}, got {formula!r}")
    return formula


def upper_activity(frames: np.ndarray, idx: np.ndarray, formula: str = DEFAULT_RIG_FDD) -> float:
    """FDD's ``s`` of one sequence ``(T, C)`` over channels ``idx`` (see the module docstring)."""
    squared = np.asarray(frames, np.float64)[:, idx] ** 2
    if check_formula(formula) == "summed":
        return float(np.std(squared.sum(axis=1)))
    return float(np.std(squared, axis=0).mean())


def sequence_terms(pred: np.ndarray, gt: np.ndarray, *, mouth_channels: np.ndarray | None = None,
                   upper_channels: np.ndarray | None = None, fdd_formula: str = DEFAULT_RIG_FDD) -> dict[str, float]:
    """Per-sequence values: ``frames``, ``MBE``, ``LBE`` (with mouth channels), ``s_gt``/``s_pred`` (FDD by ``fdd_formula``)."""
    p, g = _pair(pred, gt)
    terms = {"frames": float(len(p)), "MBE": _mean_frame_l2(p, g, _channels(None, p.shape[1]))}
    if mouth_channels is not None:
        terms["LBE"] = _mean_frame_l2(p, g, _channels(mouth_channels, 0))
    if upper_channels is not None:
        upper = _channels(upper_channels, 0)
        terms["s_gt"], terms["s_pred"] = upper_activity(g, upper, fdd_formula), upper_activity(p, upper, fdd_formula)
    return terms


def sequence_values(terms: dict[str, float]) -> dict[str, float]:
    out = {k: terms[k] for k in ("MBE", "LBE") if k in terms}
    out.update(sequence_fdd(terms))
    return out


def reduce_terms(terms: Iterable[dict[str, float]]) -> dict[str, float]:
    """MBE, LBE, FDD and ABS_FDD, each a plain mean over sequences (sequence-weighted)."""
    rows = list(terms)
    if not rows:
        raise ValueError("no sequence to reduce")
    out = {k: float(np.mean([r[k] for r in rows])) for k in ("MBE", "LBE") if all(k in r for r in rows)}
    out.update(reduce_fdd(rows))
    return out


def mbe(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], channels: np.ndarray | None = None) -> float:
    """Mean blendshape error: mean over sequences of the mean per-frame L2 error over ``channels`` (all by default)."""
    pairs = _pairs(preds, gts)
    idx = _channels(channels, pairs[0][0].shape[1])
    return float(np.mean([_mean_frame_l2(p, g, idx) for p, g in pairs]))


def lbe(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], mouth_channels: np.ndarray) -> float:
    """Lip blendshape error: :func:`mbe` restricted to the mouth channels."""
    return reduce_terms(sequence_terms(p, g, mouth_channels=mouth_channels) for p, g in _pairs(preds, gts))["LBE"]


def fdd_per_sequence(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], upper_channels: np.ndarray,
                     formula: str = DEFAULT_RIG_FDD) -> np.ndarray:
    idx = _channels(upper_channels, 0)
    return np.array([upper_activity(g, idx, formula) - upper_activity(p, idx, formula) for p, g in _pairs(preds, gts)])


def fdd(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], upper_channels: np.ndarray, formula: str = DEFAULT_RIG_FDD) -> float:
    """Upper-face dynamics deviation on raw channel values: mean over sequences of s_gt - s_pred."""
    return float(fdd_per_sequence(preds, gts, upper_channels, formula).mean())


def abs_fdd(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], upper_channels: np.ndarray, formula: str = DEFAULT_RIG_FDD) -> float:
    return float(np.abs(fdd_per_sequence(preds, gts, upper_channels, formula)).mean())
