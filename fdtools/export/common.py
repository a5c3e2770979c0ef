"""What every exporter shares: the dataset facts it needs, atomic file writes, audio beside.

An exporter is ``export(seq, info, out_dir, options) -> list[Path]`` writing one sequence. Files are
written to a hidden temporary name and moved into place when complete, so an interrupted export
never leaves a half-written file under its final name.
"""

from __future__ import annotations

import math
import os
import shutil
import uuid
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from fdtools.errors import ConfigError
from fdtools.records import file_stem  # noqa: F401  (exporters name their files with it)

AUDIO_SAMPLE_RATE = 16_000


@dataclass(frozen=True)
class ExportInfo:
    """Dataset-level facts an exporter needs (read once from the store)."""

    store: str
    dataset: str
    kind: str  # "vertex" or "rig"
    fps: float
    channel_names: tuple[str, ...] | None
    faces: np.ndarray | None = field(default=None, compare=False)
    extra: dict[str, Any] = field(default_factory=dict, compare=False)
    units: str = "unknown"  # of the frames ("m", "mm", "unitless", ...), as the store records them


class SequenceFiles(list):
    """The files an exporter wrote for one sequence, plus facts for the sequence's report entry
    (``report``: e.g. how many values were clamped); a plain list where no such facts exist."""

    def __init__(self, files: list[Path], report: dict[str, Any] | None = None) -> None:
        super().__init__(files)
        self.report = dict(report or {})


@contextmanager
def atomic_file(path: Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; move it onto ``path`` only when the block succeeds."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.partial{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


@contextmanager
def atomic_folder(path: Path) -> Iterator[Path]:
    """Yield a temporary folder beside ``path``; it replaces ``path`` only when the block succeeds."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.partial")
    tmp.mkdir()
    try:
        yield tmp
        old = None
        if path.exists():
            old = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.old")
            os.replace(path, old)
        os.replace(tmp, path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def write_audio_beside(seq: Any, path: Path) -> Path | None:
    """Write the sequence's 16 kHz audio as a 16-bit WAV at ``path``; None when it has no audio.

    The store keeps ``round(T * 16000 / fps)`` samples; when that rounds down, one zero sample is
    appended so the file covers all T frames and a re-ingest (which keeps the frames the audio
    covers) gets every frame back.
    """
    from fdtools.audio.io import write_wav

    if not seq.n_samples:
        return None
    audio = seq.audio
    covering = int(math.ceil(seq.n_frames * AUDIO_SAMPLE_RATE / seq.fps - 1e-9))
    if 0 < covering - len(audio) <= 1:
        audio = np.concatenate([audio, np.zeros(covering - len(audio), np.float32)])
    with atomic_file(path) as tmp:
        write_wav(tmp.with_suffix(".wav"), audio, AUDIO_SAMPLE_RATE)
        os.replace(tmp.with_suffix(".wav"), tmp)
    return path


def frame_times(n_frames: int, fps: float) -> np.ndarray:
    """Frame i at i / fps seconds (the store's alignment rule)."""
    return np.arange(n_frames, dtype=np.float64) / float(fps)


def vertex_frames(seq: Any) -> np.ndarray:
    """Frames of a vertex sequence as (T, V, 3) float32."""
    return seq.frames.reshape(seq.n_frames, -1, 3)


def option_or(options: dict[str, Any], key: str, default: Any) -> Any:
    """``options[key]``, or ``default`` when it is missing or None (0 stays 0, to be range-checked)."""
    value = options.get(key)
    return default if value is None else value


def require_kind(info: ExportInfo, kind: str, fmt: str) -> None:
    if info.kind != kind:
        raise ConfigError(f"{info.store}/{info.dataset}: export format {fmt!r} needs a {kind} dataset; this one is {info.kind}")
