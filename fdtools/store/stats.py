"""Exact streaming per-channel statistics, mergeable across sequences (Chan et al. parallel update).

The writer keeps one :class:`RunningStats` per subject. Merging them gives the dataset statistics,
and merging them shifted by each subject's template gives the displacement statistics, without a
second pass over the frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


BLOCK_ELEMENTS = 1 << 20  # ~8 MiB of float64 per block


@dataclass
class RunningStats:
    """Count, mean, sum of squared deviations, min and max per channel, in float64."""

    n_channels: int
    count: int = 0
    mean: np.ndarray = field(default=None)  # type: ignore[assignment]
    m2: np.ndarray = field(default=None)  # type: ignore[assignment]
    minimum: np.ndarray = field(default=None)  # type: ignore[assignment]
    maximum: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        if self.mean is None:
            self.mean = np.zeros(self.n_channels)
            self.m2 = np.zeros(self.n_channels)
            self.minimum = np.full(self.n_channels, np.inf)
            self.maximum = np.full(self.n_channels, -np.inf)

    def update(self, frames: np.ndarray) -> None:
        """Fold (T, C) frames into the statistics, in row blocks so the float64 copy stays small."""
        rows = max(1, BLOCK_ELEMENTS // max(1, frames.shape[1] if frames.ndim > 1 else 1))
        for start in range(0, frames.shape[0], rows):
            self._update_block(frames[start:start + rows])

    def _update_block(self, block: np.ndarray) -> None:
        n = block.shape[0]
        if n == 0:
            return
        deviations = block.astype(np.float64)
        block_mean = deviations.mean(axis=0)
        deviations -= block_mean
        block_m2 = np.einsum("ij,ij->j", deviations, deviations)  # no (T, C) temporary
        self._merge(n, block_mean, block_m2, block.min(axis=0), block.max(axis=0))

    def _merge(self, n: int, mean: np.ndarray, m2: np.ndarray, minimum: np.ndarray, maximum: np.ndarray) -> None:
        total = self.count + n
        delta = mean - self.mean
        self.mean = self.mean + delta * (n / total)
        self.m2 = self.m2 + m2 + delta**2 * (self.count * n / total)
        self.count = total
        self.minimum = np.minimum(self.minimum, minimum)
        self.maximum = np.maximum(self.maximum, maximum)

    def merge(self, other: "RunningStats") -> "RunningStats":
        """Fold another accumulator into this one (in place); returns self."""
        if other.count:
            self._merge(other.count, other.mean, other.m2, other.minimum, other.maximum)
        return self

    def shifted(self, offset: np.ndarray) -> "RunningStats":
        """Statistics of the same values minus ``offset`` (std is unchanged)."""
        offset = np.asarray(offset, np.float64).reshape(-1)
        return RunningStats(self.n_channels, self.count, self.mean - offset, self.m2.copy(), self.minimum - offset, self.maximum - offset)

    @property
    def std(self) -> np.ndarray:
        """Population standard deviation (ddof = 0)."""
        return np.sqrt(self.m2 / self.count) if self.count else np.zeros(self.n_channels)

    def as_arrays(self) -> dict[str, np.ndarray]:
        return {"mean": self.mean, "std": self.std, "min": self.minimum, "max": self.maximum}


def save_stats(path: Path, stats: dict[str, RunningStats]) -> None:
    """Persist several accumulators exactly (for resuming an interrupted ingest); atomic."""
    arrays: dict[str, np.ndarray] = {"keys": np.array(list(stats), dtype=str)}
    for i, s in enumerate(stats.values()):
        arrays.update({f"{i}_count": np.array(s.count), f"{i}_mean": s.mean, f"{i}_m2": s.m2, f"{i}_min": s.minimum, f"{i}_max": s.maximum})
    tmp = path.with_name(f".{path.name}.tmp.npz")
    np.savez(tmp, **arrays)
    tmp.replace(path)


def load_stats(path: Path) -> dict[str, RunningStats]:
    with np.load(path, allow_pickle=False) as z:
        keys = [str(k) for k in z["keys"]]
        return {
            k: RunningStats(int(z[f"{i}_mean"].shape[0]), int(z[f"{i}_count"]), z[f"{i}_mean"], z[f"{i}_m2"], z[f"{i}_min"], z[f"{i}_max"])
            for i, k in enumerate(keys)
        }
