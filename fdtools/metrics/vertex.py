"""Objective metrics for vertex animation (FaceFormer / CodeTalker / FaceDiffuser definitions).

Every function takes *lists* of sequences, prediction and ground truth pairwise, each ``(T, V, 3)``
(or ``(T, 3V)``); each pair is cut to the shorter length, as the reference evaluation does. With
e_{t,v} = ||gt_{t,v} - pred_{t,v}||_2 and frames t running over all sequences concatenated:

* **MVE** = mean over all frames and all vertices of e_{t,v}  (frame-weighted)
* **LVE** = mean over all frames of max over lip vertices of e_{t,v}^2  (the *squared* L2 of the worst
  lip vertex per frame; FaceFormer / CodeTalker)
* **FDD** = mean over sequences of (s_gt - s_pred), where s = mean over upper-face vertices of
  std over time of ||x_{t,v} - template_v||_2^2  (CodeTalker); ``abs_fdd`` averages |s_gt - s_pred|.

Values are in the dataset's stored units (see ``Dataset.units`` / ``normalization``); no rescaling.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def _as_vertices(array: np.ndarray) -> np.ndarray:
    array = np.asarray(array, dtype=np.float64)
    if array.ndim == 2:
        if array.shape[1] % 3:
            raise ValueError(f"expected (T, 3V) or (T, V, 3), got shape {array.shape}")
        array = array.reshape(array.shape[0], -1, 3)
    if array.ndim != 3 or array.shape[2] != 3:
        raise ValueError(f"expected (T, V, 3), got shape {array.shape}")
    return array


def _pairs(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray]]:
    if len(preds) != len(gts) or not preds:
        raise ValueError(f"need equally many predictions and ground truths (got {len(preds)} and {len(gts)})")
    out = []
    for p, g in zip(preds, gts):
        p, g = _as_vertices(p), _as_vertices(g)
        if p.shape[1] != g.shape[1]:
            raise ValueError(f"vertex counts differ: {p.shape[1]} vs {g.shape[1]}")
        n = min(len(p), len(g))
        out.append((p[:n], g[:n]))
    return out


def vertex_errors(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Per-frame, per-vertex L2 errors ``(T, V)``."""
    return np.linalg.norm(_as_vertices(gt) - _as_vertices(pred), axis=-1)


def mve(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray]) -> float:
    """Mean vertex error: mean over all frames and vertices of the L2 error."""
    errors = [vertex_errors(p, g) for p, g in _pairs(preds, gts)]
    return float(np.concatenate([e.reshape(-1) for e in errors]).mean())


def lve(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], lip_vertices: np.ndarray) -> float:
    """Lip vertex error: mean over frames of the max over lip vertices of the squared L2 error."""
    lips = np.asarray(lip_vertices, dtype=np.int64)
    if lips.size == 0:
        raise ValueError("the lip region is empty")
    per_frame = [(vertex_errors(p, g)[:, lips] ** 2).max(axis=1) for p, g in _pairs(preds, gts)]
    return float(np.concatenate(per_frame).mean())


def _motion_std(frames: np.ndarray, template: np.ndarray, region: np.ndarray) -> float:
    disp = frames[:, region] - np.asarray(template, np.float64).reshape(-1, 3)[region][None]
    return float(np.std(np.sum(disp**2, axis=-1), axis=0).mean())


def fdd_per_sequence(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], templates: Sequence[np.ndarray], upper_vertices: np.ndarray) -> np.ndarray:
    """s_gt - s_pred per sequence (positive: the prediction moves the upper face less than the truth)."""
    region = np.asarray(upper_vertices, dtype=np.int64)
    pairs = _pairs(preds, gts)
    if len(templates) != len(pairs):
        raise ValueError("need one template per sequence")
    return np.array([_motion_std(g, t, region) - _motion_std(p, t, region) for (p, g), t in zip(pairs, templates)])


def fdd(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], templates: Sequence[np.ndarray], upper_vertices: np.ndarray) -> float:
    """Upper-face dynamics deviation: mean over sequences of s_gt - s_pred."""
    return float(fdd_per_sequence(preds, gts, templates, upper_vertices).mean())


def abs_fdd(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], templates: Sequence[np.ndarray], upper_vertices: np.ndarray) -> float:
    """Mean over sequences of |s_gt - s_pred|."""
    return float(np.abs(fdd_per_sequence(preds, gts, templates, upper_vertices)).mean())
