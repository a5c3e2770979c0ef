"""Channel naming for rig and blendshape data: ARKit tables (:mod:`.arkit`) and the Maya Ray rig (:mod:`.ray`).

:func:`name_permutation` is the one place where a source's column order is turned into the store's
channel order; every rig reader remaps by name through it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fdtools.rigs.arkit import (
    ARKIT_51,
    ARKIT_52,
    F51_ORDER,
    HEAD_EYE_ROTATIONS,
    LLF_52,
    LLF_ROTATIONS,
    MEDIAPIPE_ORDER,
    UnknownChannelNameError,
    arkit_channel_groups,
    canonical_arkit_name,
    canonical_rotation_name,
)
from fdtools.rigs.ray import RayRig, generic_channel_names, parse_ray_controls, ray_channel_groups, synthetic_ray_rig


def name_permutation(source: Sequence[str], target: Sequence[str]) -> tuple[np.ndarray, list[str], list[str]]:
    """Column indices into ``source`` that produce ``target`` order, plus the names that do not fit.

    Returns ``(index, missing, extra)``: ``frames[:, index]`` is in ``target`` order when ``missing``
    is empty; ``missing`` lists target names absent from ``source`` and ``extra`` the source names
    the target does not use. Raises ValueError when ``source`` repeats a name.
    """
    position: dict[str, int] = {}
    for i, name in enumerate(source):
        if name in position:
            raise ValueError(f"channel {name!r} appears twice")
        position[name] = i
    missing = [n for n in target if n not in position]
    wanted = set(target)
    extra = [n for n in source if n not in wanted]
    index = np.array([position.get(n, -1) for n in target], dtype=np.int64)
    return index, missing, extra


__all__ = [
    "ARKIT_51",
    "ARKIT_52",
    "F51_ORDER",
    "HEAD_EYE_ROTATIONS",
    "LLF_52",
    "LLF_ROTATIONS",
    "MEDIAPIPE_ORDER",
    "RayRig",
    "UnknownChannelNameError",
    "arkit_channel_groups",
    "canonical_arkit_name",
    "canonical_rotation_name",
    "generic_channel_names",
    "name_permutation",
    "parse_ray_controls",
    "ray_channel_groups",
    "synthetic_ray_rig",
]
