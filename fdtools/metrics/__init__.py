"""Objective metrics, each defined once with its reduction documented; pure functions of arrays.

:mod:`fdtools.metrics.vertex`: MVE, LVE (max squared L2 over lip vertices, mean over frames), FDD.
:mod:`fdtools.metrics.rig`: MBE, LBE (mean per-frame L2 over mouth channels, mean over sequences), FDD.
:mod:`fdtools.metrics.fdd`: FDD's per-sequence value and reduction, shared by both kinds.
:mod:`fdtools.metrics.diversity`: the paper's Diversity across conditions, sample diversity across seeds.
:func:`mean_over_replicates`: Test-B's average of metrics over conditions (and samples).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from fdtools.metrics import diversity, rig, vertex


def mean_over_replicates(per_replicate: Mapping[object, Mapping[str, float]]) -> dict[str, float]:
    """Average each metric over replicates (e.g. Test-B conditions): each replicate counts once.

    ``per_replicate`` maps a replicate key (a condition, or a (condition, sample) pair) to the
    metrics computed over all test sequences under that replicate.
    """
    if not per_replicate:
        raise ValueError("no replicate to average")
    names = [k for k in next(iter(per_replicate.values())) if all(k in m for m in per_replicate.values())]
    return {k: float(np.mean([m[k] for m in per_replicate.values()])) for k in names}


__all__ = ["diversity", "mean_over_replicates", "rig", "vertex"]
