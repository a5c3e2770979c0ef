"""Clips to animate: audio files, folders of them, and sequences of a store (for evaluation)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fdtools.errors import AudioDecodeError, ConfigError, FormatError, SourceNotFoundError

AUDIO_SUFFIXES = (".wav", ".flac", ".ogg", ".mp3", ".m4a", ".aiff", ".aif")


@dataclass
class ClipSource:
    """One clip: its name, 16 kHz mono audio and, optionally, the face it belongs to.

    ``subject`` is the owner of the animated face (a store sequence's subject; None for a bare audio
    file, whose animation takes its condition's face), ``template`` that face's neutral mesh, and
    ``n_frames`` the frame count to generate (a ground-truth length; None = from the audio), counted
    at ``fps`` (None = the run's motion fps; a store sequence counts at its native fps, which the
    sampler converts to the run's, e.g. 60 fps BEAT takes for a 30 fps run).
    """

    name: str
    audio: np.ndarray
    n_frames: int | None = None
    fps: float | None = None
    subject: str | None = None
    template: np.ndarray | None = None
    sentence: str | None = None
    labels: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_file(cls, path: str | Path, *, name: str | None = None) -> "ClipSource":
        path = Path(path)
        audio, rate = read_audio_file(path)
        return cls(name=name or path.stem, audio=audio, sentence=path.stem,
                   provenance={"audio_file": str(path.resolve()), "audio_source_rate": rate})

    @classmethod
    def from_store_sequence(cls, dataset: Any, name: str) -> "ClipSource":
        """A ground-truth sequence of a store dataset: its audio, frame count, subject and template."""
        seq = dataset.sequence(name)
        row = dataset.row(name)
        return cls(name=name, audio=seq.audio, n_frames=int(row["frame_count"]), fps=float(row["fps"]), subject=row["subject"],
                   template=seq.template, sentence=row.get("sentence") or None, labels=dict(row.get("labels") or {}),
                   provenance={"store": str(dataset.store.path), "dataset": dataset.name, "sequence": name})


    def frames_at(self, fps: float) -> int | None:
        """``n_frames`` at ``fps``: every ``stride``-th frame for an integer ratio (as training keeps), else floor."""
        if self.n_frames is None or self.fps is None or abs(self.fps - fps) < 1e-9:
            return self.n_frames
        ratio = self.fps / fps
        if abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 1:
            return -(-self.n_frames // int(round(ratio)))
        return max(1, int(self.n_frames / ratio + 1e-9))


def read_audio_file(path: Path) -> tuple[np.ndarray, int]:
    """Any file soundfile or librosa reads, any rate and channel count -> (16 kHz mono float32, source rate)."""
    from fdtools.audio.io import load_audio_16k

    try:
        return load_audio_16k(path)
    except AudioDecodeError as first:  # not for a truncated or non-finite file: those are damaged, not undecodable
        try:  # formats libsndfile lacks (e.g. some mp3/m4a) through librosa's audioread fallback
            import warnings

            import librosa

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                native_rate = int(librosa.get_samplerate(str(path)))
                audio, _ = librosa.load(str(path), sr=16_000, mono=True)
        except Exception:
            raise first from None
        if audio.size == 0:
            raise FormatError(path, "audio file holds no samples") from None
        if not np.isfinite(audio).all():
            raise FormatError(path, "audio contains NaN or Inf samples") from None
        return np.ascontiguousarray(audio, np.float32), native_rate


def find_audio_files(path: str | Path) -> list[Path]:
    """``path`` itself, or the audio files of a folder (sorted, not recursive)."""
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.exists():
        raise SourceNotFoundError(f"{path}: no such audio file or folder")
    files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in AUDIO_SUFFIXES)
    if not files:
        raise SourceNotFoundError(f"{path}: folder holds no audio files ({', '.join(AUDIO_SUFFIXES)})")
    return files


def load_template(path: str | Path) -> np.ndarray:
    """Neutral face vertices ``(V, 3)`` from an OBJ or PLY file."""
    from fdtools.formats.meshes import read_mesh

    path = Path(path)
    if not path.is_file():
        raise SourceNotFoundError(f"{path}: template mesh not found")
    if path.suffix.lower() not in (".obj", ".ply"):
        raise ConfigError(f"{path}: templates are read from .obj or .ply files")
    vertices, _ = read_mesh(path)
    return np.asarray(vertices, np.float32)
