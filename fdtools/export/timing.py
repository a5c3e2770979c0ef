"""``export --fps``: a sequence resampled to the frame rate of the tool that will play it.

glTF has no frame rate of its own: Blender places keys at ``time * scene fps``, so 60 fps keys on a
24 fps scene fall between its frames. Resampling the export to the scene's rate puts one key on
every frame of the tool. Frame ``k`` of the result sits at ``k / fps`` seconds (the store's alignment
rule) and is the linear interpolation of the two stored frames around that time (the last stored
frame is held for times past it); the frame count is ``round(T * fps / source fps)``, so the clip
keeps its duration and the audio, written as it is, still lines up. Every frame of the result counts
as data (no filled frames) and it has no capture timestamps, so timecodes are uniform.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from fdtools.errors import ConfigError

MAX_EXPORT_FPS = 1000.0


def check_export_fps(value: Any) -> float:
    """``--fps`` as a float in (0, 1000], or a one-line ConfigError."""
    try:
        fps = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"--fps must be a number of frames per second, got {value!r}") from None
    if not (math.isfinite(fps) and 0 < fps <= MAX_EXPORT_FPS):
        raise ConfigError(f"--fps must be in (0, {MAX_EXPORT_FPS:g}] frames per second, got {value}")
    return fps


def resample_positions(n_frames: int, source_fps: float, fps: float) -> np.ndarray:
    """For each frame of the result, its position in stored frames (fractional; ``round(T*fps/source)`` of them)."""
    count = max(1, int(round(n_frames * fps / source_fps)))
    positions = np.arange(count, dtype=np.float64) * (source_fps / fps)
    snapped = np.round(positions)
    positions = np.where(np.abs(positions - snapped) < 1e-9, snapped, positions)  # exact stored frames stay exact
    return np.minimum(positions, n_frames - 1)


def resample_frames(frames: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Frames at fractional ``positions``: linear interpolation between the stored frames around each."""
    lower = np.floor(positions).astype(np.int64)
    upper = np.minimum(lower + 1, len(frames) - 1)
    weight = (positions - lower).astype(np.float64)[:, None]
    mixed = frames[lower].astype(np.float64) * (1.0 - weight) + frames[upper].astype(np.float64) * weight
    return mixed.astype(frames.dtype, copy=False)


class ResampledSequence:
    """A store :class:`~fdtools.store.reader.Sequence` seen at another frame rate (what exporters read)."""

    def __init__(self, source: Any, fps: float) -> None:
        self.source = source
        self.name, self.subject, self.notes = source.name, source.subject, source.notes
        self.fps = float(fps)
        self.positions = resample_positions(source.n_frames, source.fps, self.fps)
        self.n_frames = len(self.positions)
        self.n_samples = source.n_samples
        self.timestamps = None
        self._frames: np.ndarray | None = None

    @property
    def frames(self) -> np.ndarray:
        if self._frames is None:
            self._frames = resample_frames(np.asarray(self.source.frames), self.positions)
        return self._frames

    def read_frames(self, start: int, stop: int) -> np.ndarray:
        return self.frames[max(0, int(start)):max(0, int(stop))]

    @property
    def vertices(self) -> np.ndarray:
        return self.frames.reshape(self.n_frames, -1, 3)

    @property
    def valid(self) -> np.ndarray:
        return np.ones(self.n_frames, np.uint8)

    @property
    def audio(self) -> np.ndarray:
        return self.source.audio

    @property
    def template(self) -> np.ndarray | None:
        return self.source.template

    @property
    def duration(self) -> float:
        return self.n_frames / self.fps


def resample_sequence(seq: Any, fps: float) -> ResampledSequence:
    """``seq`` at ``fps`` frames per second (see the module notes)."""
    return ResampledSequence(seq, fps)
