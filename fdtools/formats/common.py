"""Small pieces several vertex-format readers share: sequence audio, frame-number notes, .npy files, options."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fdtools.audio.io import load_audio_16k
from fdtools.errors import FormatError
from fdtools.formats.base import FormatOption


def load_sequence_audio(root: Path, relative: str, sequence: str, *, also_looked_for: str | None = None) -> tuple[np.ndarray, int]:
    """Load a sequence's audio file (``root / relative``) as 16 kHz mono: (samples, source rate).

    Raises:
        FormatError: the file is missing (naming the sequence) or unreadable.
    """
    path = root / relative
    if not path.is_file():
        where = f" (also looked for {also_looked_for})" if also_looked_for else ""
        raise FormatError(path, f"audio for {sequence} not found{where}")
    return load_audio_16k(path)


def frame_number_notes(numbers: Sequence[int]) -> dict[str, Any]:
    """First and last frame number of a sorted sequence of frame files, and the numbers missing between."""
    notes: dict[str, Any] = {"frame_ids_first": numbers[0], "frame_ids_last": numbers[-1]}
    missing = sorted(set(range(numbers[0], numbers[-1] + 1)) - set(numbers))
    if missing:
        notes["missing_frame_ids"] = missing
    return notes


def open_npy(path: Path) -> np.ndarray:
    """Memory-map a ``.npy`` file (never unpickling object arrays); FormatError when it is unreadable."""
    try:
        return np.load(path, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError) as err:
        raise FormatError(path, f"unreadable .npy ({err})") from err


def vertices_option(default: int, topology: str) -> FormatOption:
    """The ``vertices`` option: the expected vertex count per frame (smaller only for reduced test meshes)."""
    return FormatOption(
        "vertices",
        int,
        default,
        f"expected vertex count per frame ({default} for {topology}; smaller only for reduced test meshes)",
    )


__all__ = ["frame_number_notes", "load_sequence_audio", "open_npy", "vertices_option"]
