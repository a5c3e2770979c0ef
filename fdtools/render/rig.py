"""Rig (blendshape / control) previews: channel-group curves with a moving time cursor, and a cheap
2-D face proxy driven by ARKit-named channels.

Curves are drawn with matplotlib once per page of ``window`` seconds; each video frame is that page's
image with the cursor drawn in, so the cost per frame is a copy and a line.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

PREFERRED_GROUPS = ("mouth", "upper_face")
CURSOR_COLOR = np.array([220, 30, 30], np.uint8)
LEGEND_CHANNELS = 6  # the most active channels of a page get a legend entry


def preview_groups(channel_names: list[str], channel_groups: dict[str, list[str]]) -> dict[str, list[str]]:
    """The channel groups to plot: mouth and upper face when the rig defines them, else its groups, else all channels."""
    chosen = {g: channel_groups[g] for g in PREFERRED_GROUPS if g in channel_groups}
    if not chosen:
        chosen = dict(list(channel_groups.items())[:3])
    if not chosen:
        chosen = {"channels": list(channel_names)}
    known = set(channel_names)
    return {g: [c for c in names if c in known] for g, names in chosen.items() if any(c in known for c in names)}


@dataclass
class CurvePage:
    image: np.ndarray                 # (H, W, 3) uint8
    first_frame: int
    x_of_frame: Callable[[float], np.ndarray]  # frame index -> pixel column per axes
    axes_rows: list[tuple[int, int]]  # (top, bottom) pixel rows per axes


class RigCurves:
    """Pages of curves: one column per source (ground truth, predictions), one row per channel group."""

    def __init__(self, labels: list[str], groups: dict[str, list[int]], group_channel_names: dict[str, list[str]],
                 ranges: dict[str, tuple[float, float]], fps: float, *, window_frames: int, width: int, height: int) -> None:
        self.labels, self.groups, self.names = labels, groups, group_channel_names
        self.ranges, self.fps, self.window = ranges, fps, int(window_frames)
        self.width, self.height = width, height

    def page(self, first_frame: int, windows: list[np.ndarray]) -> CurvePage:
        """Draw the page starting at ``first_frame``; ``windows[s]`` holds source s's frames of the page (all channels)."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        dpi = 100
        fig = Figure(figsize=(self.width / dpi, self.height / dpi), dpi=dpi)
        canvas = FigureCanvasAgg(fig)
        n_rows, n_cols = len(self.groups), len(self.labels)
        axes = fig.subplots(n_rows, n_cols, squeeze=False, sharex=True)
        t0, t1 = first_frame / self.fps, (first_frame + self.window - 1) / self.fps
        colors = [f"C{i % 10}" for i in range(64)]
        for col, (label, data) in enumerate(zip(self.labels, windows)):
            times = (first_frame + np.arange(len(data))) / self.fps
            for row, (group, idx) in enumerate(self.groups.items()):
                ax = axes[row][col]
                values = data[:, idx] if len(data) else np.zeros((0, len(idx)))
                activity = values.std(axis=0) if len(values) > 1 else np.zeros(len(idx))
                legend = set(np.argsort(-activity)[:LEGEND_CHANNELS]) if len(idx) else set()
                for k in range(len(idx)):
                    ax.plot(times, values[:, k], lw=1.0 if k in legend else 0.6, alpha=1.0 if k in legend else 0.45,
                            color=colors[k % len(colors)], label=self.names[group][k] if k in legend else None)
                lo, hi = self.ranges[group]
                pad = 0.05 * max(hi - lo, 1e-6)
                ax.set_ylim(lo - pad, hi + pad)
                ax.set_xlim(t0, max(t1, t0 + 1 / self.fps))
                ax.tick_params(labelsize=7)
                ax.set_title(f"{label} - {group}", fontsize=9, loc="left")
                if legend:
                    ax.legend(fontsize=6, loc="upper right", ncol=2, framealpha=0.7)
                if row == n_rows - 1:
                    ax.set_xlabel("time (s)", fontsize=8)
        fig.tight_layout(pad=0.6)
        canvas.draw()
        image = np.asarray(canvas.buffer_rgba())[..., :3].copy()
        height = image.shape[0]
        boxes = [ax.get_window_extent() for row in axes for ax in row]
        lefts = np.array([b.x0 for b in boxes])
        rights = np.array([b.x1 for b in boxes])
        rows = [(int(height - b.y1), int(height - b.y0)) for b in boxes]
        span = max(t1 - t0, 1 / self.fps)

        def x_of_frame(frame: float) -> np.ndarray:
            frac = (frame / self.fps - t0) / span
            return np.clip(lefts + frac * (rights - lefts), 0, image.shape[1] - 1).astype(int)

        return CurvePage(image, first_frame, x_of_frame, rows)

    @staticmethod
    def with_cursor(page: CurvePage, frame: int) -> np.ndarray:
        image = page.image.copy()
        for x, (top, bottom) in zip(page.x_of_frame(frame), page.axes_rows):
            image[top:bottom, max(0, x - 1):x + 1] = CURSOR_COLOR
        return image


# -- a schematic face for ARKit-named channels ------------------------------------------------------

ARKIT_PROXY_CHANNELS = ("jawOpen", "mouthClose", "mouthSmileLeft", "mouthSmileRight", "mouthFunnel", "mouthPucker",
                        "eyeBlinkLeft", "eyeBlinkRight", "browInnerUp", "browDownLeft", "browDownRight",
                        "browOuterUpLeft", "browOuterUpRight", "eyeWideLeft", "eyeWideRight")


def has_face_proxy(channel_names: list[str]) -> bool:
    """True when the channels are ARKit-named (enough of them to drive the schematic face)."""
    return {"jawOpen", "eyeBlinkLeft", "eyeBlinkRight"} <= set(channel_names)


class FaceProxy:
    """A flat cartoon face (head, eyes, brows, mouth) posed from ARKit blendshape weights, drawn with numpy."""

    def __init__(self, channel_names: list[str], size: int = 200) -> None:
        self.size = size
        self.index = {name: channel_names.index(name) for name in ARKIT_PROXY_CHANNELS if name in channel_names}
        ys, xs = np.mgrid[0:size, 0:size].astype(np.float32)
        self.x, self.y = xs / size, ys / size

    def _w(self, frame: np.ndarray, name: str) -> float:
        i = self.index.get(name)
        return float(np.clip(frame[i], 0.0, 1.0)) if i is not None else 0.0

    def _ellipse(self, cx: float, cy: float, rx: float, ry: float) -> np.ndarray:
        return ((self.x - cx) / max(rx, 1e-4)) ** 2 + ((self.y - cy) / max(ry, 1e-4)) ** 2 <= 1.0

    def draw(self, frame: np.ndarray) -> np.ndarray:
        w = lambda n: self._w(frame, n)  # noqa: E731 - short local accessor
        img = np.full((self.size, self.size, 3), 255, np.uint8)
        head = self._ellipse(0.5, 0.52, 0.36, 0.45)
        img[head] = (238, 208, 180)
        img[head & ~self._ellipse(0.5, 0.52, 0.35, 0.44)] = (120, 90, 70)
        for side, cx in (("Left", 0.35), ("Right", 0.65)):
            # ARKit's "Left" is the subject's left, which the viewer sees on the right
            cx = 1.0 - cx
            openness = max(0.0, 1.0 - w(f"eyeBlink{side}")) * (1.0 + 0.5 * w(f"eyeWide{side}"))
            eye = self._ellipse(cx, 0.42, 0.07, 0.045 * openness + 0.004)
            img[eye] = (255, 255, 255)
            img[eye & self._ellipse(cx, 0.42, 0.025, 0.025)] = (60, 40, 30)
            lift = 0.05 * w("browInnerUp") + 0.04 * w(f"browOuterUp{side}") - 0.04 * w(f"browDown{side}")
            brow = (np.abs(self.y - (0.33 - lift)) < 0.012) & (np.abs(self.x - cx) < 0.08)
            img[brow] = (80, 55, 40)
        smile = 0.5 * (w("mouthSmileLeft") + w("mouthSmileRight"))
        narrow = 0.5 * w("mouthPucker") + 0.35 * w("mouthFunnel")
        opening = w("jawOpen") * (1.0 - 0.8 * w("mouthClose"))
        mouth_w = 0.13 * (1.0 + 0.45 * smile - narrow)
        mouth = self._ellipse(0.5, 0.72 - 0.01 * smile, mouth_w, 0.012 + 0.085 * opening)
        img[mouth] = (150, 40, 50)
        img[mouth & self._ellipse(0.5, 0.72, mouth_w * 0.8, 0.07 * opening)] = (70, 15, 25)
        return img
