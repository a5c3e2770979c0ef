"""Diversity of several predictions of the same audio: across subject conditions or across samples.

* **Diversity** (the paper's, FaceDiffuser ``compute_diversity``): for one test sequence with
  predictions P_1..P_S under S training-subject conditions, the mean over pairs i < j of
  (mean over frames and vertices of ||P_i - P_j||_2); then the mean over test sequences.
  With the same noise under every condition (fdtools' default) it measures how much the *condition*
  changes the output; with the reference's fresh noise per condition (``sample.condition_noise:
  per_condition``) it includes sampling randomness too.
* **Sample diversity** (fdtools): the same pairwise formula across K samples (seeds) of one
  condition, optionally restricted to a region, plus the per-channel standard deviation across
  samples (``sample_spread``).

Vertex data (``(N, T, V, 3)`` or ``(N, T, 3V)``) take the L2 norm per vertex and average over
vertices; rig data (``(N, T, C)``) take the L2 norm over the (selected) channels per frame, the way
MBE does.
"""

from __future__ import annotations

from collections.abc import Iterable
from itertools import combinations

import numpy as np


def _stack(predictions: np.ndarray | Iterable[np.ndarray], kind: str) -> np.ndarray:
    arr = np.asarray(predictions if isinstance(predictions, np.ndarray) else np.stack(list(predictions)), np.float64)
    if kind == "vertex":
        if arr.ndim == 3:
            if arr.shape[2] % 3:
                raise ValueError(f"expected (N, T, 3V) or (N, T, V, 3), got {arr.shape}")
            arr = arr.reshape(arr.shape[0], arr.shape[1], -1, 3)
        if arr.ndim != 4 or arr.shape[3] != 3:
            raise ValueError(f"expected (N, T, V, 3), got {arr.shape}")
    elif kind == "rig":
        if arr.ndim != 3:
            raise ValueError(f"expected (N, T, C), got {arr.shape}")
    else:
        raise ValueError(f"kind must be 'vertex' or 'rig', got {kind!r}")
    return arr


def pairwise_distance(predictions: np.ndarray | Iterable[np.ndarray], kind: str, region: np.ndarray | None = None) -> float:
    """Mean over pairs i < j of the mean per-frame (and per-vertex) L2 distance between predictions.

    ``region``: vertex indices (vertex data) or channel indices (rig data); all by default.
    """
    arr = _stack(predictions, kind)
    if arr.shape[0] < 2:
        raise ValueError("diversity needs at least two predictions")
    if region is not None:
        region = np.asarray(region, np.int64)
        if region.size == 0:
            raise ValueError("the region is empty")
        arr = arr[:, :, region]
    # the last axis is xyz (vertex: then mean over frames and vertices) or the channels (rig: over frames)
    dists = [np.linalg.norm(arr[i] - arr[j], axis=-1).mean() for i, j in combinations(range(len(arr)), 2)]
    return float(np.mean(dists))


def spread(predictions: np.ndarray | Iterable[np.ndarray], kind: str, region: np.ndarray | None = None) -> float:
    """Mean over frames and coordinates (channels) of the standard deviation across predictions."""
    arr = _stack(predictions, kind)
    if region is not None:
        arr = arr[:, :, np.asarray(region, np.int64)]
    return float(arr.std(axis=0).mean())


def condition_diversity(per_sequence: Iterable[np.ndarray | Iterable[np.ndarray]], kind: str = "vertex") -> float:
    """The paper's Diversity: mean over test sequences of :func:`pairwise_distance` over conditions."""
    values = [pairwise_distance(p, kind) for p in per_sequence]
    if not values:
        raise ValueError("no sequence to compute diversity over")
    return float(np.mean(values))
