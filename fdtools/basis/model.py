"""The blendshape basis: a neutral mesh plus named per-vertex delta shapes, and how rig channels drive it.

A mesh of the basis for shape weights ``w`` (S,) is ``neutral + sum_s w_s * deltas[s]``. Rig channels
reach shapes by name (:func:`fdtools.retarget.matching.columns_by_name`: exact, else the same canonical
spelling, so ``eyeBlinkLeft`` drives ``eyeBlink_L`` and ``browInnerUp`` drives both ``browInnerUp_L``
and ``browInnerUp_R``); :class:`ChannelBinding` records which channel drives which shape and what is
left over on either side.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fdtools.errors import ConfigError, FormatError
from fdtools.rigs.arkit import ARKIT_52, arkit_channel_groups, canonicalize_names

# Vertices a shape group moves by more than this fraction of the group's largest displacement make
# up the group's derived region (``mouth``, ``upper_face``, ...).
REGION_THRESHOLD = 0.01


@dataclass
class BlendshapeBasis:
    """Neutral mesh (V, 3), faces (F, 3) or None, and one delta (V, 3) per named shape."""

    neutral: np.ndarray  # (V, 3) float32
    names: tuple[str, ...]
    deltas: np.ndarray  # (S, V, 3) float32, shape minus neutral
    faces: np.ndarray | None = None  # (F, 3) int64, 0-based triangles
    units: str = "unknown"
    regions: dict[str, np.ndarray] = field(default_factory=dict)  # name -> sorted vertex ids
    source: str = ""

    def __post_init__(self) -> None:
        where = self.source or "basis"
        self.neutral = np.asarray(self.neutral, np.float32)
        self.deltas = np.asarray(self.deltas, np.float32)
        self.names = tuple(str(n) for n in self.names)
        if self.neutral.ndim != 2 or self.neutral.shape[1] != 3 or not len(self.neutral):
            raise FormatError(where, f"neutral mesh must be (V, 3) vertices, got shape {self.neutral.shape}")
        if self.deltas.shape != (len(self.names), *self.neutral.shape):
            raise FormatError(where, f"{len(self.names)} shape names but deltas of shape {self.deltas.shape} "
                                     f"for a {self.n_vertices}-vertex neutral")
        if not self.names:
            raise FormatError(where, "no blendshapes")
        repeated = sorted({n for n in self.names if self.names.count(n) > 1})
        if repeated:
            raise FormatError(where, f"shape name(s) repeated: {', '.join(repeated)}")
        if not (np.isfinite(self.neutral).all() and np.isfinite(self.deltas).all()):
            raise FormatError(where, "non-finite vertex coordinates")
        if self.faces is not None:
            self.faces = np.asarray(self.faces, np.int64)
            if self.faces.ndim != 2 or self.faces.shape[1] != 3 or (len(self.faces) and (self.faces.min() < 0 or self.faces.max() >= self.n_vertices)):
                raise FormatError(where, f"faces must be (F, 3) indices below {self.n_vertices}")

    @property
    def n_vertices(self) -> int:
        return int(self.neutral.shape[0])

    @property
    def n_shapes(self) -> int:
        return len(self.names)

    def evaluate(self, weights: np.ndarray) -> np.ndarray:
        """Vertices (T, V, 3) float32 for shape weights (T, S) (linear, weights taken as given)."""
        weights = np.asarray(weights, np.float32)
        if weights.ndim != 2 or weights.shape[1] != self.n_shapes:
            raise ValueError(f"weights must be (T, {self.n_shapes}), got {weights.shape}")
        flat = weights @ self.deltas.reshape(self.n_shapes, -1)
        return flat.reshape(len(weights), self.n_vertices, 3) + self.neutral

    def region(self, name: str) -> np.ndarray:
        """Vertex ids of region ``name``: a stored region, else the vertices a channel group's shapes move.

        Channel groups are the ARKit ones (``mouth``, ``upper_face``, ``jaw``, ``eyes``, ``brows`` ...):
        a vertex belongs when one of the group's shapes moves it by more than 1% of the group's largest
        displacement.
        """
        if name in self.regions:
            return np.asarray(self.regions[name], np.int64)
        groups = self.shape_groups()
        if name not in groups:
            known = sorted({*self.regions, *groups})
            raise ConfigError(f"{self.source or 'basis'}: no region {name!r} (regions: {', '.join(known) or 'none'})")
        index = [self.names.index(s) for s in groups[name]]
        moved = np.linalg.norm(self.deltas[index], axis=2).max(axis=0)
        return np.nonzero(moved > REGION_THRESHOLD * moved.max())[0].astype(np.int64)

    def shape_groups(self) -> dict[str, list[str]]:
        """ARKit channel groups over this basis's shapes (shapes read through their ARKit names)."""
        canonical, _ = canonicalize_names(self.names)
        by_arkit: dict[str, list[str]] = {}
        for shape, arkit in zip(self.names, canonical):
            if arkit:
                by_arkit.setdefault(arkit, []).append(shape)
        groups = arkit_channel_groups([n for n in ARKIT_52 if n in by_arkit])
        return {g: [s for n in members for s in by_arkit[n]] for g, members in groups.items()}

    def subset(self, names: Sequence[str]) -> "BlendshapeBasis":
        index = [self.names.index(n) for n in names]
        return BlendshapeBasis(self.neutral, tuple(names), self.deltas[index], self.faces, self.units, dict(self.regions), self.source)


def arkit_channels_of(shape_names: Sequence[str]) -> list[str]:
    """The channel names a basis's shapes stand for: ARKit names (Apple order) where a shape is one,
    then the other shapes under their own names. ``browInnerUp_L`` and ``_R`` give one ``browInnerUp``."""
    canonical, _ = canonicalize_names(shape_names)
    arkit = {c for c in canonical if c}
    others = [s for s, c in zip(shape_names, canonical) if not c]
    return [n for n in ARKIT_52 if n in arkit] + others


@dataclass(frozen=True)
class ChannelBinding:
    """Which rig channel drives which basis shape (by name), and what is left unbound."""

    channels: tuple[str, ...]
    shapes: tuple[str, ...]
    shape_channel: np.ndarray  # (S,) channel index driving each shape, -1: none (held at 0)

    @property
    def unbound_shapes(self) -> list[str]:
        return [s for s, c in zip(self.shapes, self.shape_channel) if c < 0]

    @property
    def unused_channels(self) -> list[str]:
        used = set(int(c) for c in self.shape_channel if c >= 0)
        return [c for i, c in enumerate(self.channels) if i not in used]

    def matrix(self) -> np.ndarray:
        """(C, S) 0/1 matrix: shape weights = channel weights @ matrix."""
        m = np.zeros((len(self.channels), len(self.shapes)), np.float32)
        for s, c in enumerate(self.shape_channel):
            if c >= 0:
                m[c, s] = 1.0
        return m

    def shape_weights(self, frames: np.ndarray) -> np.ndarray:
        """Shape weights (T, S) from channel frames (T, C); unbound shapes are 0."""
        frames = np.asarray(frames, np.float32)
        return np.where(self.shape_channel >= 0, frames[:, np.maximum(self.shape_channel, 0)], 0.0).astype(np.float32)

    def as_dict(self) -> dict:
        return {"bound": {s: self.channels[c] for s, c in zip(self.shapes, self.shape_channel) if c >= 0},
                "unbound_shapes": self.unbound_shapes, "unused_channels": self.unused_channels}


def bind_channels(channels: Sequence[str], basis: BlendshapeBasis, *, where: str = "") -> ChannelBinding:
    """Bind rig ``channels`` to ``basis`` shapes by name; ConfigError when no channel names any shape."""
    from fdtools.retarget.matching import columns_by_name

    binding = ChannelBinding(tuple(channels), basis.names, columns_by_name(list(channels), list(basis.names)))
    if not (binding.shape_channel >= 0).any():
        raise ConfigError(f"{where or 'rig'}: no channel name matches a shape of basis {basis.source or ''} "
                          f"(channels: {', '.join(list(channels)[:6])}{' ...' if len(channels) > 6 else ''}; "
                          f"shapes: {', '.join(basis.names[:6])}{' ...' if basis.n_shapes > 6 else ''})")
    return binding


def preview_binding(channels: Sequence[str], basis_path: str | Path | None = None, *,
                    load: Callable[[str | Path], BlendshapeBasis] | None = None) -> tuple[BlendshapeBasis, ChannelBinding] | None:
    """The basis (``basis_path``, else :func:`.readers.default_basis_path`) and binding to show rig
    ``channels`` on, or None when there is no basis or (for the default one) no channel names a shape.
    ``load`` reads the basis (default :func:`.readers.read_basis`; a caching one for repeated calls)."""
    from fdtools.basis.readers import default_basis_path, read_basis

    explicit = basis_path is not None
    path = basis_path if explicit else default_basis_path()
    if path is None:
        return None
    basis = (load or read_basis)(path)
    try:
        return basis, bind_channels(channels, basis, where="rig")
    except ConfigError:
        if explicit:
            raise
        return None
