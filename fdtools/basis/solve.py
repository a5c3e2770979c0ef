"""The blendshape solve: per-frame channel weights in [0, 1] that rebuild a vertex sequence on a basis.

For vertex offsets ``y_t`` (frame minus neutral, on the mask's vertices) and the channels' shapes
``E`` (C, 3R: a channel drives every shape bound to it), the weights ``W`` (T, C) minimise

    sum_t  1/2 |E^T w_t - y_t|^2 / s  +  l2/2 |w_t|^2  +  l1 sum_c w_tc
           + symmetry/2 sum_(L,R) (w_tL - w_tR)^2  +  exclusive sum_(a,b) w_ta w_tb
    + smooth/2 sum_t |w_t - w_(t-1)|^2,      0 <= w <= 1,

``s`` being the mean squared norm of a channel's shape on the mask, so the weights of the terms are
relative to one shape's energy whatever the basis units and mask size (Audio2Face's solver options:
L2/L1 regularisation, temporal smoothing, symmetric and mutually exclusive pairs).

* Without ``smooth`` the frames are independent: a primal active-set method (Lawson-Hanson style
  for box constraints) runs on all frames at once, one batched linear solve per iteration; it ends
  when every frame meets the KKT conditions (exact to ``tol``).
* With ``smooth`` the frames are coupled; ADMM splits the box from the quadratic, whose per-iteration
  system diagonalises in closed form (the path Laplacian by an orthonormal DCT-II, the C x C matrix by
  its eigenvectors), warm-started from the per-frame solve.

Channels no bound shape moves on the mask are not observable there: held at 0 and reported.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from fdtools.basis.model import BlendshapeBasis, ChannelBinding, bind_channels
from fdtools.errors import ConfigError

# Pairs that should not be active together (ARKit names, matched to the channels by spelling).
DEFAULT_EXCLUSIVE_PAIRS: tuple[tuple[str, str], ...] = (
    ("jawLeft", "jawRight"), ("mouthLeft", "mouthRight"),
    ("eyeLookInLeft", "eyeLookOutLeft"), ("eyeLookInRight", "eyeLookOutRight"),
    ("eyeLookUpLeft", "eyeLookDownLeft"), ("eyeLookUpRight", "eyeLookDownRight"),
    ("mouthSmileLeft", "mouthFrownLeft"), ("mouthSmileRight", "mouthFrownRight"),
    ("eyeWideLeft", "eyeBlinkLeft"), ("eyeWideRight", "eyeBlinkRight"),
)  # fmt: skip
# ADMM's starting penalty relative to the mean eigenvalue of the (normalised) Gram matrix. On the ICT
# head with the real Live Link Face take, 0.01 took 49-136 iterations for --smooth 0.1-10, against
# 148-387 for 0.1 and 165-409 for sqrt(lam_min * lam_max).
ADMM_RHO = 0.01
_BATCH = 2048  # frames per batched linear solve (bounds the (n, C, C) temporaries)
_MULTI_RELEASE_ITERATIONS = 20  # then one constraint released per frame and iteration (no cycling)


@dataclass(frozen=True)
class SolveOptions:
    """Weights of the solve's terms (see the module docstring) and its stopping rules."""

    l2: float = 0.0
    l1: float = 0.0
    smooth: float = 0.0
    symmetry: float = 0.0
    exclusive: float = 0.0
    exclusive_pairs: tuple[tuple[str, str], ...] | None = None  # None: DEFAULT_EXCLUSIVE_PAIRS
    tol: float = 1e-9
    max_iter: int = 200
    admm_tol: float = 1e-6
    admm_max_iter: int = 5000

    def check(self) -> None:
        for name in ("l2", "l1", "smooth", "symmetry", "exclusive"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0 or value > 1e6:
                raise ConfigError(f"--{name} must be a finite number in [0, 1e6], got {value}")
        if not (0 < self.tol < 1) or not (0 < self.admm_tol < 1) or self.max_iter < 1 or self.admm_max_iter < 1:
            raise ConfigError("solver tolerances must lie in (0, 1) and iteration limits be >= 1")


@dataclass
class SolveReport:
    """How a solve went: iterations, frames that missed the tolerance, residuals."""

    frames: int = 0
    iterations: int = 0
    unconverged_frames: int = 0
    admm_iterations: int = 0
    residual_rms: list[float] = field(default_factory=list)  # per frame, basis units, on the mask

    def merge(self, other: "SolveReport") -> None:
        self.frames += other.frames
        self.iterations = max(self.iterations, other.iterations)
        self.unconverged_frames += other.unconverged_frames
        self.admm_iterations = max(self.admm_iterations, other.admm_iterations)
        self.residual_rms += other.residual_rms

    def as_dict(self) -> dict[str, Any]:
        rms = np.asarray(self.residual_rms or [0.0])
        return {"frames": self.frames, "active_set_iterations": self.iterations, "unconverged_frames": self.unconverged_frames,
                "admm_iterations": self.admm_iterations, "residual_rms_mean": float(rms.mean()), "residual_rms_max": float(rms.max())}


def _pairs_present(pairs: Sequence[tuple[str, str]], channels: Sequence[str]) -> list[tuple[int, int]]:
    from fdtools.retarget.matching import columns_by_name

    found = []
    for a, b in pairs:
        ia, ib = columns_by_name(list(channels), [a, b])
        if ia >= 0 and ib >= 0 and ia != ib:
            found.append((int(ia), int(ib)))
    return found


def symmetric_pairs(channels: Sequence[str]) -> list[tuple[int, int]]:
    """(left, right) channel indices whose names differ only in the side (``eyeBlinkLeft``/``eyeBlinkRight``)."""
    from fdtools.retarget.matching import canonical_key

    keys = [canonical_key(c) for c in channels]
    left = {k.words: i for i, k in enumerate(keys) if k.side == "left" and not k.approximate}
    return [(left[k.words], i) for i, k in enumerate(keys) if k.side == "right" and not k.approximate and k.words in left]


class BlendshapeSolver:
    """A solve of ``channels`` on ``basis`` restricted to ``mask`` (vertex ids; None: every vertex)."""

    def __init__(self, basis: BlendshapeBasis, channels: Sequence[str], *, mask: np.ndarray | None = None,
                 options: SolveOptions = SolveOptions(), binding: ChannelBinding | None = None) -> None:
        options.check()
        self.basis, self.options = basis, options
        self.channels = tuple(channels)
        self.binding = binding or bind_channels(self.channels, basis, where="solve channels")
        vertices = np.arange(basis.n_vertices) if mask is None else np.unique(np.asarray(mask, np.int64))
        if not len(vertices) or vertices.min() < 0 or vertices.max() >= basis.n_vertices:
            raise ConfigError(f"mask must name vertices of the {basis.n_vertices}-vertex basis")
        deltas = basis.deltas if mask is None else basis.deltas[:, vertices]
        shapes = self.binding.matrix() @ deltas.reshape(basis.n_shapes, -1)  # (C, 3R)
        coords = (3 * vertices[:, None] + np.arange(3)).reshape(-1)
        moving = np.abs(shapes).max(axis=0) > 0
        self.rows = coords[moving]  # flat (x0, y0, z0, x1 ...) columns of a frame that some channel moves
        shapes = shapes[:, moving].astype(np.float64)
        norms = np.einsum("cr,cr->c", shapes, shapes)
        self.observable = norms > 1e-12 * max(float(norms.max(initial=0.0)), 1e-300)
        if not self.observable.any():
            raise ConfigError("no channel's shapes move a vertex of the mask")
        self.shapes = shapes[self.observable]  # (Co, R)
        self.scale = float(norms[self.observable].mean())
        self.gram_data = self.shapes @ self.shapes.T / self.scale
        self.gram = self._regularised_gram()
        # Frames are projected in float32 onto an orthonormal basis of the shapes' span, then mapped back
        # in float64: the rounding is not amplified by the shapes' conditioning. The basis comes from the
        # Cholesky factor of the Gram matrix (shapes = L Q^T), ten times faster than a QR of the tall
        # shapes^T and orthonormal far beyond float32 for any Gram matrix Cholesky accepts.
        try:
            chol = np.linalg.cholesky(self.gram_data * self.scale)
            q = np.linalg.solve(chol, self.shapes).T  # (R, Co), Q^T Q = I
            self._r = chol.T  # E y = L (Q^T y): rows of the projection are (y Q) L^T
        except np.linalg.LinAlgError:  # dependent shapes (solvable with --l2): QR copes with a singular factor
            q, self._r = np.linalg.qr(self.shapes.T)
        n_coords = 3 * basis.n_vertices
        self._q = np.zeros((n_coords, q.shape[1]), np.float32)
        self._q[self.rows] = q
        self._coords = None if len(coords) == n_coords else coords  # None: every coordinate is fitted
        self.n_fitted = len(coords)
        self._neutral = basis.neutral.reshape(-1).astype(np.float32)

    @property
    def unobservable(self) -> list[str]:
        return [c for c, ok in zip(self.channels, self.observable) if not ok]

    def _regularised_gram(self) -> np.ndarray:
        o = self.options
        names = [c for c, ok in zip(self.channels, self.observable) if ok]
        g = self.gram_data + o.l2 * np.eye(len(names))
        if o.symmetry:
            for a, b in symmetric_pairs(names):
                p = np.zeros(len(names))
                p[a], p[b] = 1.0, -1.0
                g += o.symmetry * np.outer(p, p)
        if o.exclusive:
            for a, b in _pairs_present(DEFAULT_EXCLUSIVE_PAIRS if o.exclusive_pairs is None else o.exclusive_pairs, names):
                g[a, b] += o.exclusive
                g[b, a] += o.exclusive
        try:
            np.linalg.cholesky(g)
        except np.linalg.LinAlgError:
            why = ("--exclusive is too large for this basis: the problem is no longer convex" if o.exclusive
                   else "two channels' shapes are linearly dependent on this mask; add --l2 (e.g. 1e-4)")
            raise ConfigError(why) from None
        return g

    def project(self, frames: np.ndarray, neutral: np.ndarray | None = None, *, in_place: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """``(E y_t / s, |y_t|^2)`` of flat frames (n, 3V), ``y`` = frame minus the neutral (the basis's, or
        ``neutral`` (V, 3)) on the mask: all :meth:`solve` needs, so long sequences are read in chunks.
        ``in_place`` lets a float32 ``frames`` array be overwritten by ``y`` (saves a copy per chunk)."""
        ref = self._neutral if neutral is None else np.asarray(neutral, np.float32).reshape(-1)
        if in_place and isinstance(frames, np.ndarray) and frames.dtype == np.float32 and frames.flags.writeable:
            y = np.subtract(frames, ref, out=frames)
        else:
            y = np.asarray(frames, np.float32) - ref
        coefficients = (y @ self._q).astype(np.float64)
        fitted = y if self._coords is None else y[:, self._coords]
        return coefficients @ self._r / self.scale, np.einsum("tr,tr->t", fitted, fitted, dtype=np.float64)

    def solve(self, projected: np.ndarray, sq_norms: np.ndarray) -> tuple[np.ndarray, SolveReport]:
        """Weights (T, C) float32 of one sequence from :meth:`project`'s output (stacked over its chunks)."""
        data_rhs = np.asarray(projected, np.float64)
        rhs = data_rhs - self.options.l1
        w, iterations, pending = box_qp(self.gram, rhs, tol=self.options.tol, max_iter=self.options.max_iter)
        report = SolveReport(frames=len(rhs), iterations=iterations, unconverged_frames=int(len(pending)))
        if self.options.smooth and len(rhs) > 1:
            w, report.admm_iterations = smooth_box_qp(self.gram, rhs, self.options.smooth, w, tol=self.options.admm_tol,
                                                      max_iter=self.options.admm_max_iter)
        # |E^T w - y|^2 = s (w'G w - 2 w'(E y / s)) + |y|^2 with the data term's G
        sq = (np.einsum("tc,cd,td->t", w, self.gram_data, w) - 2 * np.einsum("tc,tc->t", w, data_rhs)) * self.scale + np.asarray(sq_norms)
        report.residual_rms = np.sqrt(np.maximum(sq, 0.0) / self.n_fitted).tolist()
        out = np.zeros((len(rhs), len(self.channels)), np.float32)
        out[:, self.observable] = w
        return out, report

    def solve_frames(self, frames: np.ndarray, neutral: np.ndarray | None = None) -> tuple[np.ndarray, SolveReport]:
        """Weights (T, C) of flat frames (T, 3V) held in memory (:meth:`project` then :meth:`solve`)."""
        return self.solve(*self.project(frames, neutral))


def _subspace_solve(gram: np.ndarray, rhs: np.ndarray, w: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Per frame: minimise over the free variables with the others held at their values in ``w``."""
    f = free.astype(np.float64)
    held = w * (1.0 - f)
    b = f * (rhs - held @ gram) + held
    out = np.empty_like(w)
    eye = np.eye(gram.shape[0])
    for start in range(0, len(w), _BATCH):
        sl = slice(start, start + _BATCH)
        fs = f[sl]
        m = gram[None] * (fs[:, :, None] * fs[:, None, :]) + eye[None] * (1.0 - fs)[:, :, None]
        out[sl] = np.linalg.solve(m, b[sl][..., None])[..., 0]
    return out


def box_qp(gram: np.ndarray, rhs: np.ndarray, *, lower: float = 0.0, upper: float = 1.0, tol: float = 1e-9,
           max_iter: int = 200) -> tuple[np.ndarray, int, np.ndarray]:
    """Minimise ``1/2 w'Gw - b_t'w`` over ``lower <= w <= upper`` for every row ``b_t`` of ``rhs`` at once.

    Returns ``(W, iterations, unconverged frame ids)``. ``gram`` must be symmetric positive definite.
    Starts from the clipped unconstrained solution; each iteration solves every pending frame on its
    free set, steps back to the first bound it would cross (fixing that variable), or, when the step is
    feasible, frees the bound variables whose multipliers have the wrong sign.
    """
    t, _ = rhs.shape
    w = np.clip(np.linalg.solve(gram, rhs.T).T, lower, upper)
    state = np.zeros(w.shape, np.int8)  # -1 at lower, +1 at upper, 0 free
    state[w <= lower], state[w >= upper] = -1, 1
    pending = np.arange(t)
    iterations = 0
    eps = 1e-12
    while pending.size and iterations < max_iter:
        iterations += 1
        wp, sp, bp = w[pending], state[pending], rhs[pending]
        free = sp == 0
        z = _subspace_solve(gram, bp, wp, free)
        d = z - wp
        below, above = free & (z < lower - eps), free & (z > upper + eps)
        out = below | above
        blocked = out.any(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(below, (lower - wp) / d, np.where(above, (upper - wp) / d, np.inf))
        alpha = np.where(blocked, np.clip(ratio.min(axis=1, initial=np.inf), 0.0, 1.0), 1.0)
        wn = wp + alpha[:, None] * d
        hit = out & (ratio <= alpha[:, None] + eps)
        sp = np.where(hit & below, -1, np.where(hit & above, 1, sp)).astype(np.int8)
        wn = np.where(sp == -1, lower, np.where(sp == 1, upper, np.clip(wn, lower, upper)))
        grad = wn @ gram - bp
        violation = np.where(sp == -1, -grad, np.where(sp == 1, grad, 0.0))
        violation[blocked] = 0.0
        release = violation > tol
        if iterations > _MULTI_RELEASE_ITERATIONS:  # one per frame: the subspace step then moves it inwards
            worst = violation.argmax(axis=1)
            release = release & (np.arange(release.shape[1])[None, :] == worst[:, None])
        sp[release] = 0
        done = ~blocked & ~release.any(axis=1)
        w[pending], state[pending] = wn, sp
        pending = pending[~done]
    return w, iterations, pending


def smooth_box_qp(gram: np.ndarray, rhs: np.ndarray, smooth: float, start: np.ndarray, *, lower: float = 0.0, upper: float = 1.0,
                  tol: float = 1e-6, max_iter: int = 5000) -> tuple[np.ndarray, int]:
    """Minimise ``sum_t 1/2 w_t'Gw_t - b_t'w_t + smooth/2 sum_t |w_t - w_(t-1)|^2`` in the box (ADMM).

    Returns the (feasible) weights and the iteration count. Stops when the primal and dual residuals
    are below ``tol`` per entry.
    """
    from scipy.fft import dct, idct

    t, c = rhs.shape
    lam, q = np.linalg.eigh(gram)
    sigma = 2.0 - 2.0 * np.cos(np.pi * np.arange(t) / t)  # path-Laplacian eigenvalues (DCT-II basis)
    rho = ADMM_RHO * float(lam.mean())  # then adapted by residual balancing
    z = np.clip(start, lower, upper).astype(np.float64)
    u = np.zeros_like(z)
    bound = tol * math.sqrt(t * c)
    iteration = 0
    for iteration in range(1, max_iter + 1):
        r = rhs + rho * (z - u)
        wh = (dct(r, type=2, norm="ortho", axis=0) @ q) / (lam[None, :] + rho + smooth * sigma[:, None])
        w = idct(wh @ q.T, type=2, norm="ortho", axis=0)
        z_old = z
        z = np.clip(w + u, lower, upper)
        u += w - z
        primal, dual = np.linalg.norm(w - z), rho * np.linalg.norm(z - z_old)
        if primal < bound and dual < bound:
            break
        if iteration % 10 == 0:  # residual balancing: rescale the scaled dual with rho
            if primal > 10 * dual:
                rho, u = rho * 2, u / 2
            elif dual > 10 * primal:
                rho, u = rho / 2, u * 2
    return z, iteration


def options_dict(options: SolveOptions) -> dict[str, Any]:
    return {k: (list(map(list, v)) if isinstance(v, tuple) else v) for k, v in asdict(options).items()}
