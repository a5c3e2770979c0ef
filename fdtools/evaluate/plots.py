"""PNG figures written with every evaluation report (matplotlib, Agg backend, atomic writes).

* ``curves.png``: ground truth against the K samples of the same audio for a few channels (rig) or
  vertex coordinates (the lip vertex that moves most), as the paper's UUDaMM figure;
* ``motion_heatmaps.png`` (vertex data): per-vertex mean and standard deviation over time of the
  displacement magnitude ||x_t - template||, ground truth and prediction, drawn on the mesh (frontal
  view), as the paper's BIWI figure; ``channel_activity.png`` (rig data): the same per channel;
* ``losses.png``: training and validation loss per epoch from ``RUN/metrics.jsonl``.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".png", dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)
        _pyplot().close(fig)
    return path


class PlotCollector:
    """Observes the scored samples (first member's curves; per-vertex motion statistics of all members)."""

    def __init__(self, kind: str, lips: np.ndarray, channel_names: list[str] | None) -> None:
        self.kind, self.lips, self.channel_names = kind, np.asarray(lips, np.int64), channel_names
        self.example: tuple[Any, str, list[np.ndarray]] | None = None
        self.sums: dict[str, np.ndarray] = {}
        self.count = 0

    def __call__(self, gt: Any, condition: str, samples: list[np.ndarray]) -> None:
        if self.example is None:
            self.example = (gt, condition, [np.asarray(s, np.float32) for s in samples])
        n = min(len(gt.frames), len(samples[0]))
        motion = {"gt": self._motion(gt.frames[:n], gt.template), "pred": self._motion(samples[0][:n], gt.template)}
        for key, m in motion.items():
            self.sums[f"{key}_sum"] = self.sums.get(f"{key}_sum", 0.0) + m.sum(axis=0)
            self.sums[f"{key}_sq"] = self.sums.get(f"{key}_sq", 0.0) + (m**2).sum(axis=0)
        self.count += n

    def _motion(self, frames: np.ndarray, template: np.ndarray | None) -> np.ndarray:
        frames = np.asarray(frames, np.float64)
        if self.kind == "vertex":
            return np.linalg.norm(frames.reshape(len(frames), -1, 3) - np.asarray(template, np.float64).reshape(1, -1, 3), axis=-1)
        return frames

    def mean_std(self, key: str) -> tuple[np.ndarray, np.ndarray]:
        mean = self.sums[f"{key}_sum"] / self.count
        return mean, np.sqrt(np.maximum(self.sums[f"{key}_sq"] / self.count - mean**2, 0.0))

    def write(self, out: Path, *, faces: np.ndarray | None, template: np.ndarray | None, fps: float, metrics_jsonl: list[dict],
              title: str) -> dict[str, str]:
        plots: dict[str, str] = {}
        if self.example is not None:
            plots["curves"] = str(self.curves(out / "curves.png", fps, title))
            if self.kind == "vertex" and template is not None:
                plots["motion_heatmaps"] = str(self.heatmaps(out / "motion_heatmaps.png", faces, template, title))
            elif self.kind == "rig":
                plots["channel_activity"] = str(self.channel_activity(out / "channel_activity.png", title))
        if metrics_jsonl:
            plots["losses"] = str(plot_losses(out / "losses.png", metrics_jsonl, title))
        return plots

    def curves(self, path: Path, fps: float, title: str) -> Path:
        plt = _pyplot()
        gt, condition, samples = self.example
        frames = np.asarray(gt.frames, np.float64)
        if self.kind == "vertex":
            disp = frames.reshape(len(frames), -1, 3)[:, self.lips] - np.asarray(gt.template).reshape(-1, 3)[self.lips][None]
            vertex_id = int(self.lips[np.argmax(disp.std(axis=0).max(axis=1))])
            columns = [3 * vertex_id + axis for axis in range(3)]
            names = [f"vertex {vertex_id} {'xyz'[axis]}" for axis in range(3)]
        else:
            order = self.lips[np.argsort(frames[:, self.lips].std(axis=0))[::-1]][:3]
            columns = [int(c) for c in order]
            names = [self.channel_names[c] if self.channel_names else f"channel {c}" for c in columns]
        fig, axes = plt.subplots(len(columns), 1, figsize=(9, 2.2 * len(columns)), sharex=True, squeeze=False)
        for ax, col, name in zip(axes[:, 0], columns, names):
            for k, s in enumerate(samples):
                ax.plot(np.arange(len(s)) / fps, s[:, col], lw=0.9, alpha=0.7, label=f"sample {k}" if len(samples) > 1 else "prediction")
            ax.plot(np.arange(len(frames)) / fps, frames[:, col], color="black", lw=1.6, label="ground truth")
            ax.set_ylabel(name)
        axes[0, 0].set_title(f"{title}: {gt.member} (condition {condition}), ground truth vs {len(samples)} sample(s)")
        axes[0, 0].legend(loc="upper right", fontsize=7, ncol=min(4, len(samples) + 1))
        axes[-1, 0].set_xlabel("seconds")
        return _save(fig, path)

    def heatmaps(self, path: Path, faces: np.ndarray | None, template: np.ndarray, title: str) -> Path:
        plt = _pyplot()
        verts = np.asarray(template, np.float64).reshape(-1, 3)
        fig, axes = plt.subplots(2, 2, figsize=(9, 8))
        for row, key in enumerate(("gt", "pred")):
            mean, std = self.mean_std(key)
            for col, (values, what) in enumerate(((mean, "mean"), (std, "std"))):
                ax = axes[row, col]
                if faces is not None and len(faces):
                    art = ax.tripcolor(verts[:, 0], verts[:, 1], np.asarray(faces, np.int64), values, shading="gouraud", cmap="inferno")
                else:
                    art = ax.scatter(verts[:, 0], verts[:, 1], c=values, s=4, cmap="inferno")
                ax.set_aspect("equal")
                ax.axis("off")
                ax.set_title(f"{'ground truth' if key == 'gt' else 'prediction'}: {what} of |x - template|", fontsize=9)
                fig.colorbar(art, ax=ax, shrink=0.7)
        fig.suptitle(f"{title}: per-vertex motion over {self.count} frames")
        return _save(fig, path)

    def channel_activity(self, path: Path, title: str) -> Path:
        plt = _pyplot()
        fig, axes = plt.subplots(2, 1, figsize=(max(8, 0.18 * len(self.sums["gt_sum"])), 6), sharex=True)
        x = np.arange(len(self.sums["gt_sum"]))
        for ax, index, what in ((axes[0], 0, "mean"), (axes[1], 1, "std")):
            ax.bar(x - 0.2, self.mean_std("gt")[index], width=0.4, label="ground truth")
            ax.bar(x + 0.2, self.mean_std("pred")[index], width=0.4, label="prediction")
            ax.set_ylabel(f"{what} over time")
        axes[0].legend(fontsize=8)
        axes[0].set_title(f"{title}: per-channel activity over {self.count} frames")
        if self.channel_names:
            axes[1].set_xticks(x, self.channel_names, rotation=90, fontsize=6)
        return _save(fig, path)


def plot_losses(path: Path, records: list[dict], title: str) -> Path:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    for key, label in (("train_loss", "training"), ("val_loss", "validation")):
        points = [(r["epoch"] + 1, r[key]) for r in records if r.get(key) is not None]
        if points:
            ax.plot(*zip(*points), marker="o", ms=3, label=label)
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss")
    ax.set_yscale("log")
    ax.set_title(f"{title}: loss curves (RUN/metrics.jsonl)")
    ax.legend()
    return _save(fig, path)
