"""2-D overlays drawn once and pasted onto every frame: text labels, colour scales, colour maps.

Text is rasterised with matplotlib's Agg backend (no display), a few times per video, never per frame.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=4)
def colormap_table(name: str = "viridis") -> np.ndarray:
    """(256, 3) float32 RGB lookup table of a matplotlib colour map."""
    import matplotlib

    return matplotlib.colormaps[name](np.linspace(0, 1, 256))[:, :3].astype(np.float32)


def apply_colormap(values: np.ndarray, vmax: float, name: str = "viridis") -> np.ndarray:
    """Map values in [0, vmax] to RGB (N, 3) float32; values beyond vmax saturate."""
    table = colormap_table(name)
    idx = np.clip(np.asarray(values, np.float64) / max(vmax, 1e-12), 0, 1) * 255
    return table[idx.astype(np.int64)]


def text_image(text: str, *, height: int = 22, color: str = "#202020", background: str | None = None) -> np.ndarray:
    """RGBA uint8 image of one line of text, ``height`` pixels tall."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    dpi = 100
    fig = Figure(figsize=(max(1, len(text)) * height * 0.62 / dpi + 0.1, height / dpi), dpi=dpi)
    fig.patch.set_alpha(0.0)
    canvas = FigureCanvasAgg(fig)
    renderer = canvas.get_renderer()
    label = fig.text(0.02, 0.5, text, fontsize=height * 0.62 * 72 / dpi, color=color, va="center", ha="left",
                     bbox=dict(facecolor=background, edgecolor="none", pad=1) if background else None)
    canvas.draw()
    image = np.asarray(canvas.buffer_rgba()).copy()
    right = int(label.get_window_extent(renderer).x1) + 4
    return image[:, :min(right, image.shape[1])]


def paste(frame: np.ndarray, rgba: np.ndarray, x: int, y: int) -> None:
    """Alpha-blend ``rgba`` onto ``frame`` (H, W, 3 uint8) with its top-left corner at (x, y), clipped."""
    h = min(rgba.shape[0], frame.shape[0] - y)
    w = min(rgba.shape[1], frame.shape[1] - x)
    if h <= 0 or w <= 0:
        return
    src = rgba[:h, :w].astype(np.float32)
    alpha = src[..., 3:4] / 255.0
    dst = frame[y:y + h, x:x + w].astype(np.float32)
    frame[y:y + h, x:x + w] = (src[..., :3] * alpha + dst * (1 - alpha)).astype(np.uint8)


def colorbar_image(label: str, vmax: float, *, width: int = 160, height: int = 12, name: str = "viridis") -> np.ndarray:
    """RGBA image of a horizontal colour scale from 0 to ``vmax`` with its label and end values."""
    bar = np.empty((height, width, 4), np.uint8)
    bar[..., :3] = (colormap_table(name)[np.linspace(0, 255, width).astype(int)] * 255).astype(np.uint8)[None]
    bar[..., 3] = 255
    caption = text_image(f"{label}: 0 - {vmax:.3g}", height=18)
    out = np.zeros((caption.shape[0] + height + 2, max(width, caption.shape[1]), 4), np.uint8)
    paste_rgba(out, caption, 0, 0)
    out[caption.shape[0] + 2:, :width] = bar
    return out


def paste_rgba(target: np.ndarray, rgba: np.ndarray, x: int, y: int) -> None:
    """Copy an RGBA image into an RGBA canvas (no blending), clipped."""
    h = min(rgba.shape[0], target.shape[0] - y)
    w = min(rgba.shape[1], target.shape[1] - x)
    target[y:y + h, x:x + w] = rgba[:h, :w]
