"""Vertex-region and soft-mask files used by the lip (LVE) and upper-face (FDD) metrics.

Two file kinds exist in the literature (formats.md §8):

* **index lists**: one line of 0-based vertex ids separated by ``", "`` (BIWI, Multiface) or
  ``","`` (VOCASET); commas and/or whitespace are accepted here;
* **soft masks** (MeshTalk): one float weight per vertex per line; a region is ``weight > threshold``.

:func:`load_regions` reads a directory of such files under their published names and returns
named :class:`~fdtools.formats.base.RegionSet` objects:

======================== ===================== ==================================================
file                     region name           rule
======================== ===================== ==================================================
``lve.txt``              ``lips``              index list (LVE region)
``fdd.txt``              ``upper_face``        index list (FDD region)
``neck.txt``             ``neck``              index list
``weighted_mouth_mask``  ``lips_soft``         > 0.1 (FaceDiffuser Multiface eval, 1438 vertices)
                         ``lips_soft_050``     > 0.5 (equals Multiface ``lve.txt``, 1035 vertices)
``forehead_mask``        ``upper_face_soft``   > 0.4 (FaceDiffuser Multiface eval, 656 vertices)
                         ``upper_face_soft_050`` > 0.5
``neck_mask``            ``neck_soft_050``     > 0.5
``weighted_eye_mask``    ``eyes_soft_050``     > 0.5
``eye_keypoints``        ``eye_keypoints``     > 0.5 (a 0/1 indicator)
======================== ===================== ==================================================

Every index is bounds-checked against the mesh's vertex count; problems raise
:class:`~fdtools.errors.FormatError` naming the file.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from fdtools.errors import FdtoolsDataWarning, FormatError, SourceNotFoundError
from fdtools.formats.base import RegionSet

INDEX_FILES = {"lve.txt": "lips", "fdd.txt": "upper_face", "neck.txt": "neck"}

# file name -> ((region name, threshold), ...); thresholds from formats.md §8 / facediffuser.md §8.1.
SOFT_MASK_FILES: dict[str, tuple[tuple[str, float], ...]] = {
    "weighted_mouth_mask.txt": (("lips_soft", 0.1), ("lips_soft_050", 0.5)),
    "forehead_mask.txt": (("upper_face_soft", 0.4), ("upper_face_soft_050", 0.5)),
    "neck_mask.txt": (("neck_soft_050", 0.5),),
    "weighted_eye_mask.txt": (("eyes_soft_050", 0.5),),
    "eye_keypoints.txt": (("eye_keypoints", 0.5),),
}

_SEPARATORS = re.compile(r"[,\s]+")


def read_region_file(path: str | Path, n_vertices: int) -> RegionSet:
    """Read a one-line index list (``", "``, ``","`` or whitespace separated) as a RegionSet.

    Raises:
        FormatError: a token is not an integer, an index is outside ``0..n_vertices-1``, or the
            file holds no index.
    """
    path = Path(path)
    text = _read_text(path)
    tokens = [t for t in _SEPARATORS.split(text.strip()) if t]
    if not tokens:
        raise FormatError(path, "region file holds no vertex index")
    try:
        values = np.asarray([int(t) for t in tokens], dtype=np.int64)
    except ValueError:
        bad = next(t for t in tokens if not t.lstrip("-").isdigit())
        raise FormatError(path, f"region file has a non-integer token {bad!r}") from None
    _check_bounds(path, values, n_vertices)
    unique = np.unique(values)
    if len(unique) != len(values):
        warnings.warn(f"{path}: {len(values) - len(unique)} duplicate vertex indices ignored", FdtoolsDataWarning, stacklevel=2)
    return RegionSet(indices=unique, source=path.name)


def read_soft_mask(path: str | Path, n_vertices: int, threshold: float) -> RegionSet:
    """Read a per-vertex weight file (one float per line) and keep the vertices with weight > threshold.

    Raises:
        FormatError: the line count differs from ``n_vertices``, a value is not a finite number,
            or no vertex passes the threshold.
    """
    weights = read_mask_weights(path, n_vertices)
    indices = np.flatnonzero(weights > threshold).astype(np.int64)
    if len(indices) == 0:
        raise FormatError(path, f"no vertex has weight > {threshold}")
    return RegionSet(indices=indices, source=Path(path).name, threshold=float(threshold))


def read_mask_weights(path: str | Path, n_vertices: int) -> np.ndarray:
    """Return the (n_vertices,) float64 weights of a MeshTalk-style mask file."""
    path = Path(path)
    tokens = _read_text(path).split()
    try:
        weights = np.asarray([float(t) for t in tokens], dtype=np.float64)
    except ValueError:
        raise FormatError(path, "mask file has a non-numeric value") from None
    if len(weights) != n_vertices:
        raise FormatError(path, f"mask has {len(weights)} values but the mesh has {n_vertices} vertices")
    if not np.isfinite(weights).all():
        raise FormatError(path, "mask has NaN/Inf values")
    return weights


def load_regions(path: str | Path, n_vertices: int) -> dict[str, RegionSet]:
    """Read every known region/mask file in directory ``path`` (see the module docstring).

    Unknown ``*.txt`` files are ignored with a warning, so a typo does not go unnoticed.

    Raises:
        SourceNotFoundError: ``path`` is not a directory or holds none of the known files.
        FormatError: a file is malformed or an index is out of bounds (names the file).
    """
    root = Path(path)
    if not root.is_dir():
        raise SourceNotFoundError(f"{root}: region directory not found")
    regions: dict[str, RegionSet] = {}
    for file_name, region in INDEX_FILES.items():
        if (root / file_name).is_file():
            regions[region] = read_region_file(root / file_name, n_vertices)
    for file_name, rules in SOFT_MASK_FILES.items():
        if (root / file_name).is_file():
            weights = read_mask_weights(root / file_name, n_vertices)
            for region, threshold in rules:
                indices = np.flatnonzero(weights > threshold).astype(np.int64)
                if len(indices):
                    regions[region] = RegionSet(indices=indices, source=file_name, threshold=threshold)
    known = set(INDEX_FILES) | set(SOFT_MASK_FILES)
    unknown = sorted(p.name for p in root.glob("*.txt") if p.name not in known)
    if unknown:
        warnings.warn(f"{root}: ignored unknown region files {unknown}", FdtoolsDataWarning, stacklevel=2)
    if not regions:
        raise SourceNotFoundError(f"{root}: no region files found (expected any of {', '.join(sorted(known))})")
    return regions


def write_region_file(path: str | Path, indices: np.ndarray, separator: str = ", ") -> None:
    """Write sorted unique indices on one line without a trailing newline (the published layout)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    values = np.unique(np.asarray(indices, dtype=np.int64))
    path.write_text(separator.join(str(int(v)) for v in values), encoding="ascii")


def write_soft_mask(path: str | Path, weights: np.ndarray) -> None:
    """Write one ``%.18e`` weight per line (MeshTalk's layout)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, np.asarray(weights, dtype=np.float64).reshape(-1), fmt="%.18e")


def _read_text(path: Path) -> str:
    if not path.is_file():
        raise SourceNotFoundError(f"{path}: region file not found")
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise FormatError(path, f"unreadable region file ({err})") from err


def _check_bounds(path: Path, values: np.ndarray, n_vertices: int) -> None:
    bad = values[(values < 0) | (values >= n_vertices)]
    if len(bad):
        raise FormatError(path, f"{len(bad)} vertex indices outside 0..{n_vertices - 1} (e.g. {int(bad[0])})")


__all__ = [
    "INDEX_FILES",
    "SOFT_MASK_FILES",
    "load_regions",
    "read_mask_weights",
    "read_region_file",
    "read_soft_mask",
    "write_region_file",
    "write_soft_mask",
]
