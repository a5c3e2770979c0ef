"""A compact linear basis of a vertex clip's motion: K morph targets and T x K weights.

One morph target per frame made a glTF grow with frames² (T targets, T x T weights) and three.js
drew clips past 2048 targets undeformed, with no error. Instead the clip's offsets from the
template, X (T x 3V), are written as K principal directions (the top right singular vectors) and
per-frame weights W = X Vᵀ: K·3V + T·K floats, linear in T for a given K. K is the smallest number
with which every vertex of every frame is within ``tolerance`` of the store (Euclidean distance,
measured on the float32 arrays the file holds), where ``tolerance`` is a fraction of the
template's bounding-box diagonal (store units differ: metres, millimetres, scanner units). A clip
that needs more than ``max_targets`` directions is refused with the count it would need.

Normals: the same weights drive per-target normal offsets, the least-squares fit of every frame's
area-weighted vertex normals (three.js renormalises them; Blender recomputes normals itself).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdtools.errors import ConfigError

DEFAULT_TOLERANCE = 1e-4  # of the template's bounding-box diagonal: 25 µm on a 25 cm head
DEFAULT_MAX_TARGETS = 256
THREEJS_MAX_MORPH_TARGETS = 2048  # past this three.js (r187) draws the mesh undeformed, without an error


@dataclass
class MotionBasis:
    """``frames ≈ template + weights @ targets`` (targets reshaped to (K, V, 3))."""

    targets: np.ndarray  # (K, V, 3) float32 position offsets
    weights: np.ndarray  # (T, K) float32
    max_error: float  # largest vertex distance from the stored frames, store units
    tolerance: float  # the bound it meets, store units
    normal_targets: np.ndarray | None = None  # (K, V, 3) float32 normal offsets; None without faces
    template_normals: np.ndarray | None = None  # (V, 3)


def check_basis_options(tolerance: float, max_targets: int) -> None:
    """Range checks of ``--vertex-tolerance`` and ``--max-morph-targets`` (one-line ConfigErrors)."""
    if not (np.isfinite(tolerance) and 0 < tolerance < 1):
        raise ConfigError(f"--vertex-tolerance must be in (0, 1) (a fraction of the mesh's size), got {tolerance}")
    if not (1 <= max_targets <= THREEJS_MAX_MORPH_TARGETS):
        raise ConfigError(f"--max-morph-targets must be in [1, {THREEJS_MAX_MORPH_TARGETS}] "
                          f"(three.js draws a mesh with more undeformed), got {max_targets}")


def motion_basis(frames: np.ndarray, template: np.ndarray, faces: np.ndarray | None, *, tolerance: float = DEFAULT_TOLERANCE,
                 max_targets: int = DEFAULT_MAX_TARGETS, where: str = "") -> MotionBasis:
    """The smallest basis of ``frames`` (T, V, 3) about ``template`` meeting ``tolerance`` (see the module notes)."""
    check_basis_options(tolerance, max_targets)
    frames = np.asarray(frames, np.float32)
    template = np.asarray(template, np.float32)
    n_frames, n_vertices = frames.shape[:2]
    diagonal = float(np.linalg.norm(template.max(axis=0) - template.min(axis=0))) or 1.0
    bound = tolerance * diagonal
    offsets = (frames - template[None]).reshape(n_frames, -1)
    limit = min(max_targets, n_frames, offsets.shape[1])
    if _max_error(offsets, offsets[:0]) <= bound:
        directions, count = offsets[:0], 0  # a still clip: no target at all
    else:
        size = min(8, limit)
        while True:  # more directions until the bound is met, or the limit is
            directions = _principal_directions(offsets, size)
            if _max_error(offsets, directions) <= bound or size >= limit:
                break
            size = min(2 * size, limit)
        low, high = 1, len(directions)
        while low < high:  # the smallest K within the bound (the error falls as K grows)
            middle = (low + high) // 2
            if _max_error(offsets, directions[:middle]) <= bound:
                high = middle
            else:
                low = middle + 1
        count = low
    error = _max_error(offsets, directions[:count])
    if error > bound:
        raise ConfigError(f"{where}: {n_frames} frames need more than {limit} morph targets to stay within "
                          f"--vertex-tolerance {tolerance:g} ({bound:.3g} store units; {limit} give {error:.3g}); "
                          f"raise --vertex-tolerance or --max-morph-targets (at most {THREEJS_MAX_MORPH_TARGETS}), or export "
                          f"shorter sequences")
    basis = directions[:count]
    weights = (offsets @ basis.T).astype(np.float32)
    best = MotionBasis(targets=basis.reshape(count, n_vertices, 3), weights=weights, max_error=error, tolerance=bound)
    if faces is not None and len(faces) and count:
        best.template_normals, best.normal_targets = _normal_targets(frames, template, np.asarray(faces, np.int64), weights)
    return best


def _principal_directions(offsets: np.ndarray, count: int) -> np.ndarray:
    """About the top ``count`` right singular vectors of ``offsets`` (T, D), orthonormal float32 rows.

    A randomised range finder with two power iterations (Halko et al. 2011): a few passes over the
    clip instead of a T x T eigenproblem. Approximate directions only cost a target more, since the
    caller measures the error the chosen ones actually give.
    """
    rng = np.random.default_rng(0)
    width = min(count + 8, *offsets.shape)
    sketch, _ = np.linalg.qr(offsets.T @ rng.standard_normal((offsets.shape[0], width)).astype(np.float32))
    for _ in range(2):
        sketch, _ = np.linalg.qr(offsets.T @ (offsets @ sketch))
    _, _, vt = np.linalg.svd(offsets @ sketch, full_matrices=False)
    return np.ascontiguousarray((sketch @ vt.T).T[:count], dtype=np.float32)


def _max_error(offsets: np.ndarray, basis: np.ndarray) -> float:
    """Largest vertex distance between ``offsets`` and their float32 reconstruction from ``basis`` rows."""
    worst = 0.0
    for start in range(0, len(offsets), 256):  # frame blocks: the residual is never held whole
        block = offsets[start:start + 256]
        residual = block - (block @ basis.T).astype(np.float32) @ basis if len(basis) else block
        squared = np.einsum("ij,ij->i", *(residual.reshape(-1, 3),) * 2)
        worst = max(worst, float(squared.max(initial=0.0)))
    return float(np.sqrt(worst))


def _normal_targets(frames: np.ndarray, template: np.ndarray, faces: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Template normals and per-target normal offsets: least squares of every frame's normals on the weights."""
    from fdtools.render.mesh import face_incidence, vertex_normals

    incidence = face_incidence(faces, template.shape[0])
    base = vertex_normals(template, faces, incidence)
    base[np.linalg.norm(base, axis=1) < 0.5] = (0.0, 0.0, 1.0)  # vertices on no face: glTF wants unit normals
    w = weights.astype(np.float64)
    projected = np.zeros((w.shape[1], base.size), np.float64)  # Wᵀ D, summed over frames (D never held whole)
    for start in range(0, len(frames), 64):
        block = np.stack([vertex_normals(f, faces, incidence) - base for f in frames[start:start + 64]]).reshape(-1, base.size)
        projected += w[start:start + 64].T @ block
    fit = np.linalg.lstsq(w.T @ w, projected, rcond=None)[0]
    return base, fit.astype(np.float32).reshape(w.shape[1], -1, 3)
