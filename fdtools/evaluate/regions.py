"""Named region sets for the lip and upper-face metrics, chosen with one option (``--regions``).

``default``
    fdtools' own regions: the dataset's ``lips`` / ``upper_face`` vertex regions (from ``lve.txt`` /
    ``fdd.txt``), or, for rigs, the name-based channel groups ``mouth`` / ``upper_face``
    (:func:`fdtools.rigs.arkit_channel_groups`, :func:`fdtools.rigs.ray_channel_groups`).
``reference``
    what FaceDiffuser's evaluation scripts use, so a number can be set beside the paper's tables:

    * BIWI (and any mesh without soft masks): ``lve.txt`` (4996) / ``fdd.txt`` (7784), as default;
    * Multiface: the MeshTalk soft masks thresholded as the reference does, ``weighted_mouth_mask > 0.1``
      (1438 vertices, region ``lips_soft``) and ``forehead_mask > 0.4`` (656, ``upper_face_soft``);
    * BEAT (ARKit 51): the hard-coded index masks mouth [23, 25, 27, 28, 31, 37, 39, 40, 41, 42, 47, 48]
      (12) and upper [8..21, 49, 50] (16) in the reference's channel order, FaceDiffuser's
      alphabetical 51-name list (:data:`fdtools.rigs.F51_ORDER`; that this is BEAT's order is
      unverified), mapped by name onto the store's channels. Under that order the mouth set excludes
      jawOpen and mouthClose;
    * UUDaMM (Ray rig, 192 channels in RayControls order): mouth 94-113, 146-177, 183-191 (61), upper =
      the other 131.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fdtools.errors import ConfigError
from fdtools.rigs import F51_ORDER

REGION_SETS = ("default", "reference")

BEAT_REFERENCE_MOUTH = (23, 25, 27, 28, 31, 37, 39, 40, 41, 42, 47, 48)
BEAT_REFERENCE_UPPER = tuple(range(8, 22)) + (49, 50)
UUDAMM_REFERENCE_MOUTH = tuple(range(94, 114)) + tuple(range(146, 178)) + tuple(range(183, 192))
UUDAMM_CHANNELS = 192


@dataclass
class RegionChoice:
    """The lip and upper-face index sets one evaluation uses (vertex ids, or channel ids for rigs)."""

    region_set: str
    lips: np.ndarray
    upper: np.ndarray | None
    lips_name: str
    upper_name: str | None
    source: str
    extra: dict[str, np.ndarray] = field(default_factory=dict)  # further named regions for sample diversity

    def describe(self) -> dict[str, Any]:
        return {"region_set": self.region_set, "source": self.source,
                "lips": {"name": self.lips_name, "count": int(len(self.lips))},
                "upper_face": None if self.upper is None else {"name": self.upper_name, "count": int(len(self.upper))}}


def _rig_indices(channel_names: list[str], names: list[str]) -> np.ndarray:
    lookup = {c: i for i, c in enumerate(channel_names)}
    return np.array([lookup[n] for n in names], dtype=np.int64)


def reference_rig_masks(channel_names: list[str]) -> tuple[np.ndarray, np.ndarray, str]:
    """(mouth, upper, what) channel indices of the reference's masks for this channel list."""
    if set(F51_ORDER) <= set(channel_names):
        mouth = [F51_ORDER[i] for i in BEAT_REFERENCE_MOUTH]
        upper = [F51_ORDER[i] for i in BEAT_REFERENCE_UPPER]
        return (_rig_indices(channel_names, mouth), _rig_indices(channel_names, upper),
                "FaceDiffuser BEAT index masks (mouth 12, upper 16) in its alphabetical 51-name order, mapped by name")
    if len(channel_names) == UUDAMM_CHANNELS:
        mouth = np.array(UUDAMM_REFERENCE_MOUTH, dtype=np.int64)
        upper = np.setdiff1d(np.arange(UUDAMM_CHANNELS), mouth)
        return mouth, upper, "FaceDiffuser UUDaMM index masks (mouth 61, upper 131) in RayControls channel order"
    raise ConfigError(f"--regions reference: the reference defines rig masks only for BEAT (the 51 ARKit names) and "
                      f"UUDaMM (192 Ray-rig channels); this dataset has {len(channel_names)} channels")


def resolve_regions(kind: str, region_set: str, *, regions: dict[str, np.ndarray] | None = None,
                    channel_names: list[str] | None = None, channel_groups: dict[str, list[str]] | None = None) -> RegionChoice:
    """Lip and upper-face indices of ``region_set`` for a dataset's regions or channel groups."""
    if region_set not in REGION_SETS:
        raise ConfigError(f"unknown region set {region_set!r} (choose from {', '.join(REGION_SETS)})")
    if kind == "vertex":
        regions = {k: np.asarray(v, np.int64) for k, v in (regions or {}).items()}
        names = ("lips", "upper_face")
        source = "the dataset's lve.txt / fdd.txt regions"
        if region_set == "reference" and "lips_soft" in regions and "upper_face_soft" in regions:
            names = ("lips_soft", "upper_face_soft")
            source = "FaceDiffuser Multiface soft masks: weighted_mouth_mask > 0.1, forehead_mask > 0.4"
        elif region_set == "reference":
            source = "FaceDiffuser/CodeTalker lve.txt / fdd.txt (no soft masks stored)"
        if names[0] not in regions:
            raise ConfigError(f"the dataset has no {names[0]!r} region (regions: {', '.join(regions) or 'none'}); "
                              "ingest it with --regions DIR holding lve.txt (or the MeshTalk masks)")
        extra = {k: v for k, v in regions.items() if k not in names}
        return RegionChoice(region_set, regions[names[0]], regions.get(names[1]), names[0], names[1] if names[1] in regions else None,
                            source, extra)
    if kind != "rig":
        raise ConfigError(f"unknown data kind {kind!r}")
    channel_names = list(channel_names or [])
    groups = dict(channel_groups or {})
    if region_set == "reference":
        mouth, upper, source = reference_rig_masks(channel_names)
        return RegionChoice(region_set, mouth, upper, "reference_mouth", "reference_upper", source)
    if "mouth" not in groups:
        raise ConfigError(f"the dataset has no 'mouth' channel group (groups: {', '.join(groups) or 'none'})")
    extra = {k: _rig_indices(channel_names, v) for k, v in groups.items() if k not in ("mouth", "upper_face")}
    upper = _rig_indices(channel_names, groups["upper_face"]) if "upper_face" in groups else None
    return RegionChoice(region_set, _rig_indices(channel_names, groups["mouth"]), upper, "mouth",
                        "upper_face" if upper is not None else None, "name-based channel groups", extra)
