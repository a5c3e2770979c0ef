"""Objective metrics for vertex animation (FaceFormer / CodeTalker / FaceDiffuser definitions).

Every list-level function takes *lists* of sequences, prediction and ground truth pairwise, each
``(T, V, 3)`` (or ``(T, 3V)``); each pair is cut to the shorter length, as the reference evaluation
does. With e_{t,v} = ||gt_{t,v} - pred_{t,v}||_2 and frames t running over all sequences concatenated:

* **MVE** = mean over all frames and all vertices of e_{t,v}  (frame-weighted)
* **LVE** = mean over all frames of max over lip vertices of e_{t,v}^2  (the *squared* L2 of the worst
  lip vertex per frame; FaceFormer / CodeTalker)
* **FDD** = mean over sequences of (s_gt - s_pred), where s = mean over upper-face vertices of
  std over time of ||x_{t,v} - template_v||_2^2  (CodeTalker); ``abs_fdd`` averages |s_gt - s_pred|.

The same quantities can be computed one sequence at a time (:func:`sequence_terms`) and reduced
later (:func:`reduce_terms`), so a whole test set never has to be in memory; the list-level
functions are that reduction applied to their lists, so each metric is defined exactly once.

Values are in the dataset's stored units (see ``Dataset.units`` / ``normalization``); no rescaling.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from fdtools.metrics.fdd import reduce_fdd, sequence_fdd


def _as_vertices(array: np.ndarray) -> np.ndarray:
    array = np.asarray(array, dtype=np.float64)
    if array.ndim == 2:
        if array.shape[1] % 3:
            raise ValueError(f"expected (T, 3V) or (T, V, 3), got shape {array.shape}")
        array = array.reshape(array.shape[0], -1, 3)
    if array.ndim != 3 or array.shape[2] != 3:
        raise ValueError(f"expected (T, V, 3), got shape {array.shape}")
    return array


def _pair(pred: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p, g = _as_vertices(pred), _as_vertices(gt)
    if p.shape[1] != g.shape[1]:
        raise ValueError(f"vertex counts differ: {p.shape[1]} vs {g.shape[1]}")
    n = min(len(p), len(g))
    return p[:n], g[:n]


def _pairs(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray]]:
    if len(preds) != len(gts) or not preds:
        raise ValueError(f"need equally many predictions and ground truths (got {len(preds)} and {len(gts)})")
    return [_pair(p, g) for p, g in zip(preds, gts)]


def _region(indices: np.ndarray | None, what: str) -> np.ndarray | None:
    if indices is None:
        return None
    idx = np.asarray(indices, dtype=np.int64)
    if idx.size == 0:
        raise ValueError(f"the {what} region is empty")
    return idx


def vertex_errors(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Per-frame, per-vertex L2 errors ``(T, V)``."""
    return np.linalg.norm(_as_vertices(gt) - _as_vertices(pred), axis=-1)


def motion_std(frames: np.ndarray, template: np.ndarray, region: np.ndarray) -> float:
    """s = mean over ``region`` vertices of the std over time of the squared displacement from ``template``."""
    frames = _as_vertices(frames)
    disp = frames[:, region] - np.asarray(template, np.float64).reshape(-1, 3)[region][None]
    return float(np.std(np.sum(disp**2, axis=-1), axis=0).mean())


def sequence_terms(pred: np.ndarray, gt: np.ndarray, *, lip_vertices: np.ndarray | None = None,
                   upper_vertices: np.ndarray | None = None, template: np.ndarray | None = None) -> dict[str, float]:
    """The per-sequence sums every vertex metric reduces: frames, error sums and FDD's s values.

    Keys: ``frames``, ``vertices``, ``error_sum`` (sum of e_{t,v}), ``lip_max_sq_sum`` (sum over
    frames of max over lips of e^2), ``s_gt`` / ``s_pred`` (FDD, needs ``template``).
    """
    p, g = _pair(pred, gt)
    err = np.linalg.norm(g - p, axis=-1)
    terms = {"frames": float(len(p)), "vertices": float(p.shape[1]), "error_sum": float(err.sum())}
    lips = _region(lip_vertices, "lip")
    if lips is not None:
        terms["lip_max_sq_sum"] = float((err[:, lips] ** 2).max(axis=1).sum())
    upper = _region(upper_vertices, "upper-face")
    if upper is not None:
        if template is None:
            raise ValueError("FDD needs the sequence's neutral template")
        terms["s_gt"], terms["s_pred"] = motion_std(g, template, upper), motion_std(p, template, upper)
    return terms


def sequence_values(terms: dict[str, float]) -> dict[str, float]:
    """One sequence's own MVE / LVE / FDD (for per-sequence tables)."""
    out = {"MVE": terms["error_sum"] / (terms["frames"] * terms["vertices"])}
    if "lip_max_sq_sum" in terms:
        out["LVE"] = terms["lip_max_sq_sum"] / terms["frames"]
    out.update(sequence_fdd(terms))
    return out


def reduce_terms(terms: Iterable[dict[str, float]]) -> dict[str, float]:
    """MVE and LVE frame-weighted over all sequences; FDD and ABS_FDD averaged over sequences."""
    rows = list(terms)
    if not rows:
        raise ValueError("no sequence to reduce")
    frames = sum(r["frames"] for r in rows)
    out = {"MVE": sum(r["error_sum"] for r in rows) / sum(r["frames"] * r["vertices"] for r in rows)}
    if all("lip_max_sq_sum" in r for r in rows):
        out["LVE"] = sum(r["lip_max_sq_sum"] for r in rows) / frames
    out.update(reduce_fdd(rows))
    return out


def mve(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray]) -> float:
    """Mean vertex error: mean over all frames and vertices of the L2 error."""
    return reduce_terms(sequence_terms(p, g) for p, g in _pairs(preds, gts))["MVE"]


def lve(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], lip_vertices: np.ndarray) -> float:
    """Lip vertex error: mean over frames of the max over lip vertices of the squared L2 error."""
    return reduce_terms(sequence_terms(p, g, lip_vertices=lip_vertices) for p, g in _pairs(preds, gts))["LVE"]


def fdd_per_sequence(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], templates: Sequence[np.ndarray], upper_vertices: np.ndarray) -> np.ndarray:
    """s_gt - s_pred per sequence (positive: the prediction moves the upper face less than the truth)."""
    pairs = _pairs(preds, gts)
    if len(templates) != len(pairs):
        raise ValueError("need one template per sequence")
    region = _region(upper_vertices, "upper-face")
    return np.array([motion_std(g, t, region) - motion_std(p, t, region) for (p, g), t in zip(pairs, templates)])


def fdd(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], templates: Sequence[np.ndarray], upper_vertices: np.ndarray) -> float:
    """Upper-face dynamics deviation: mean over sequences of s_gt - s_pred."""
    return float(fdd_per_sequence(preds, gts, templates, upper_vertices).mean())


def abs_fdd(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], templates: Sequence[np.ndarray], upper_vertices: np.ndarray) -> float:
    """Mean over sequences of |s_gt - s_pred|."""
    return float(np.abs(fdd_per_sequence(preds, gts, templates, upper_vertices)).mean())
