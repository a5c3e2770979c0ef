"""Exact streaming per-channel statistics, mergeable across sequences (Chan et al. parallel update)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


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

    def update(self, block: np.ndarray) -> None:
        """Fold a (T, C) block of frames into the statistics."""
        block = np.asarray(block, dtype=np.float64)
        n = block.shape[0]
        if n == 0:
            return
        block_mean = block.mean(axis=0)
        block_m2 = ((block - block_mean) ** 2).sum(axis=0)
        total = self.count + n
        delta = block_mean - self.mean
        self.mean = self.mean + delta * (n / total)
        self.m2 = self.m2 + block_m2 + delta**2 * (self.count * n / total)
        self.count = total
        np.minimum(self.minimum, block.min(axis=0), out=self.minimum)
        np.maximum(self.maximum, block.max(axis=0), out=self.maximum)

    @property
    def std(self) -> np.ndarray:
        """Population standard deviation (ddof = 0)."""
        return np.sqrt(self.m2 / self.count) if self.count else np.zeros(self.n_channels)

    def as_arrays(self) -> dict[str, np.ndarray]:
        return {"mean": self.mean, "std": self.std, "min": self.minimum, "max": self.maximum}

    def save(self, path: Path) -> None:
        """Persist the exact state (for resuming an interrupted ingest)."""
        tmp = path.with_suffix(".tmp.npz")
        np.savez(tmp, count=np.array(self.count), mean=self.mean, m2=self.m2, minimum=self.minimum, maximum=self.maximum)
        tmp.replace(path)

    @classmethod
    def load(cls, path: Path) -> "RunningStats":
        with np.load(path, allow_pickle=False) as z:
            return cls(int(z["mean"].shape[0]), int(z["count"]), z["mean"], z["m2"], z["minimum"], z["maximum"])
