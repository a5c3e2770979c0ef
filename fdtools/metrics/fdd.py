"""FDD's per-sequence value and reduction, the same for vertex and rig data.

Each kind measures its own upper-face activity ``s`` (:func:`fdtools.metrics.vertex.motion_std`,
:func:`fdtools.metrics.rig.upper_activity`) and stores ``s_gt`` / ``s_pred`` in a sequence's terms; FDD is then the
mean over sequences of ``s_gt - s_pred`` and ABS_FDD the mean of its absolute value.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np


def sequence_fdd(terms: Mapping[str, float]) -> dict[str, float]:
    """``{"FDD": s_gt - s_pred}`` of one sequence, or ``{}`` when its terms carry no upper-face values."""
    return {"FDD": terms["s_gt"] - terms["s_pred"]} if "s_gt" in terms else {}


def reduce_fdd(rows: Sequence[Mapping[str, float]]) -> dict[str, float]:
    """FDD and ABS_FDD over sequences (each counts once), or ``{}`` unless every sequence has upper-face values."""
    if not rows or not all("s_gt" in r for r in rows):
        return {}
    per_sequence = np.array([r["s_gt"] - r["s_pred"] for r in rows])
    return {"FDD": float(per_sequence.mean()), "ABS_FDD": float(np.abs(per_sequence).mean())}
