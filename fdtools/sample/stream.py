"""Live use: feed audio as it arrives, receive animation frames as soon as they are final.

:class:`StreamingSampler` runs the same windowed denoiser as offline sampling
(:mod:`fdtools.sample.engine`): a window of ``window_seconds`` is denoised once the audio covers it
plus ``context_seconds`` of look-ahead, so the frames it returns equal those of offline sampling of
the whole clip. Algorithmic latency (the first frame of a window waits for its window and the
look-ahead) is :attr:`StreamingSampler.latency_seconds`; add the measured compute time of one
window (:attr:`StreamingSampler.last_window_seconds`) for the end-to-end figure.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from fdtools.sample.engine import (AUDIO_PAD, SAMPLE_RATE, SamplerSettings, WindowDenoiser, context_frames, encode_window,
                                   frames_for_audio, make_items, resolve_precision, window_frames)

if TYPE_CHECKING:
    from fdtools.sample.run import Run

DEFAULT_STREAM_WINDOW_SECONDS = 1.0
DEFAULT_STREAM_CONTEXT_SECONDS = 0.5


class StreamingSampler:
    """Feed 16 kHz mono chunks with :meth:`feed`; call :meth:`finish` at the end of the utterance."""

    def __init__(self, run: "Run", *, subject: str | None = None, template: np.ndarray | None = None, sampler: str | None = None,
                 steps: int | None = None, eta: float | None = None, seed: int | None = None,
                 window_seconds: float = DEFAULT_STREAM_WINDOW_SECONDS, context_seconds: float = DEFAULT_STREAM_CONTEXT_SECONDS,
                 precision: str | None = None) -> None:
        self.run = run
        self.settings = SamplerSettings.resolve(run, sampler, steps, eta, seed)
        self.precision = resolve_precision(run, precision)
        items = make_items(run, [subject], template, 1, self.settings)
        self.denoiser = WindowDenoiser(run, items.subjects, items.templates, items.seeds, self.settings, self.precision)
        self.width = window_frames(run, window_seconds)
        self.context = context_frames(run, context_seconds)
        self.buffer = np.zeros(0, np.float32)
        self.buffer_offset = 0  # sample index of buffer[0]
        self.received = 0
        self.next_frame = 0
        self.finished = False
        self.last_window_seconds = 0.0

    @property
    def latency_seconds(self) -> float:
        """Seconds of audio a frame may wait for before it can be computed (window + look-ahead)."""
        return (self.width + self.context) / self.run.fps + AUDIO_PAD / SAMPLE_RATE

    def _read(self, a0: int, a1: int) -> np.ndarray:
        return self.buffer[max(0, a0 - self.buffer_offset):max(0, a1 - self.buffer_offset)]

    def _window(self, stop: int, total: int | None) -> np.ndarray:
        started = time.perf_counter()
        feats = encode_window(self.run, self._read, self.next_frame, stop, total, self.context, self.precision)
        frames = self.denoiser.denoise(feats, self.next_frame)[0]
        self.last_window_seconds = time.perf_counter() - started
        self.next_frame = stop
        keep_from = int(round(max(0, self.next_frame - self.context) * SAMPLE_RATE / self.run.fps))
        if keep_from > self.buffer_offset:  # audio no later window needs
            self.buffer = self.buffer[keep_from - self.buffer_offset:]
            self.buffer_offset = keep_from
        return frames

    def feed(self, chunk: np.ndarray) -> np.ndarray:
        """Add audio; return the frames ``(n, C)`` that became final (possibly none)."""
        if self.finished:
            raise RuntimeError("this stream is finished; start a new one")
        chunk = np.asarray(chunk, np.float32).reshape(-1)
        self.buffer = np.concatenate([self.buffer, chunk])
        self.received += chunk.size
        out = []
        while True:
            stop = self.next_frame + self.width
            needed = int(round((stop + self.context) * SAMPLE_RATE / self.run.fps)) + AUDIO_PAD
            if self.received < needed:
                break
            out.append(self._window(stop, None))
        return np.concatenate(out) if out else np.zeros((0, self.run.n_channels), np.float32)

    def finish(self) -> np.ndarray:
        """The remaining frames, up to the utterance's frame count."""
        self.finished = True
        total = frames_for_audio(self.received, self.run.fps, self.run.sample_defaults.get("frame_count", "duration"))
        out = []
        while self.next_frame < total:
            out.append(self._window(min(total, self.next_frame + self.width), total))
        return np.concatenate(out) if out else np.zeros((0, self.run.n_channels), np.float32)

    def stats(self) -> dict[str, Any]:
        return {"latency_seconds": self.latency_seconds, "last_window_seconds": self.last_window_seconds,
                "window_frames": self.width, "context_frames": self.context}
