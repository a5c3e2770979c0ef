"""Objective metrics for rig / blendshape animation (FaceDiffuser blendshape evaluation).

Every function takes lists of sequences ``(T, C)`` (prediction and ground truth pairwise, cut to
the shorter length). Reductions, as the reference implements them:

* **MBE** = mean over sequences of (mean over frames of ||pred_t - gt_t||_2 over all channels)
  (sequence-weighted)
* **LBE** = the same over the mouth channels only: a mean per-frame L2 norm (not a max of squares)
* **FDD** = mean over sequences of (s_gt - s_pred), s = mean over upper-face channels of the std over
  time of the squared raw value (the vertex formula with no template); ``abs_fdd`` uses |.|

Values are in the stored channel units (e.g. ARKit weights in [0, 1]).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def _pairs(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray]]:
    if len(preds) != len(gts) or not preds:
        raise ValueError(f"need equally many predictions and ground truths (got {len(preds)} and {len(gts)})")
    out = []
    for p, g in zip(preds, gts):
        p, g = np.asarray(p, np.float64), np.asarray(g, np.float64)
        if p.ndim != 2 or g.ndim != 2 or p.shape[1] != g.shape[1]:
            raise ValueError(f"expected (T, C) arrays with equal C, got {p.shape} and {g.shape}")
        n = min(len(p), len(g))
        out.append((p[:n], g[:n]))
    return out


def _channels(channels: np.ndarray | None, n: int) -> np.ndarray:
    if channels is None:
        return np.arange(n)
    idx = np.asarray(channels, dtype=np.int64)
    if idx.size == 0:
        raise ValueError("the channel group is empty")
    return idx


def mbe(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], channels: np.ndarray | None = None) -> float:
    """Mean blendshape error: mean over sequences of the mean per-frame L2 error over ``channels`` (all by default)."""
    pairs = _pairs(preds, gts)
    idx = _channels(channels, pairs[0][0].shape[1])
    return float(np.mean([np.linalg.norm(p[:, idx] - g[:, idx], axis=1).mean() for p, g in pairs]))


def lbe(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], mouth_channels: np.ndarray) -> float:
    """Lip blendshape error: :func:`mbe` restricted to the mouth channels."""
    return mbe(preds, gts, _channels(mouth_channels, 0))


def fdd_per_sequence(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], upper_channels: np.ndarray) -> np.ndarray:
    idx = _channels(upper_channels, 0)
    return np.array([float(np.std(g[:, idx] ** 2, axis=0).mean() - np.std(p[:, idx] ** 2, axis=0).mean()) for p, g in _pairs(preds, gts)])


def fdd(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], upper_channels: np.ndarray) -> float:
    """Upper-face dynamics deviation on raw channel values: mean over sequences of s_gt - s_pred."""
    return float(fdd_per_sequence(preds, gts, upper_channels).mean())


def abs_fdd(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], upper_channels: np.ndarray) -> float:
    return float(np.abs(fdd_per_sequence(preds, gts, upper_channels)).mean())
