"""Objective metrics, each defined once with its reduction documented.

:mod:`fdtools.metrics.vertex`: MVE, LVE (max squared L2 over lip vertices, mean over frames), FDD.
:mod:`fdtools.metrics.rig`: MBE, LBE (mean per-frame L2 over mouth channels, mean over sequences), FDD.
"""

from fdtools.metrics import rig, vertex

__all__ = ["rig", "vertex"]
