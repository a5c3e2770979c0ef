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


def frame_gaps(ids: np.ndarray) -> list[dict[str, int]]:
    """The runs of frame numbers missing between consecutive ones of the sorted ``ids``."""
    ids = np.asarray(ids)
    return [{"after": int(a), "before": int(b), "missing": int(b - a - 1)} for a, b in zip(ids[:-1], ids[1:]) if b - a > 1]


def gap_error(path: str | Path, ids: np.ndarray, what: str = "frame") -> FormatError:
    """The error for a sequence with frames missing inside it (which would shift later frames against the audio)."""
    gaps = frame_gaps(ids)
    listed = ", ".join(f"{g['after'] + 1}..{g['before'] - 1}" if g["missing"] > 1 else str(g["after"] + 1) for g in gaps[:5])
    more = f" and {len(gaps) - 5} more gap(s)" if len(gaps) > 5 else ""
    total = sum(g["missing"] for g in gaps)
    return FormatError(path, f"{total} {what}(s) missing inside the sequence ({what} numbers {listed}{more}); later frames would shift "
                             "against the audio: re-export it, or ingest with --fill-gaps (interpolated, marked invalid in the store)")


def place_frames(values: np.ndarray, positions: np.ndarray, length: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Frames at integer ``positions`` (sorted, unique, from 0) -> (``length`` frames, validity mask).

    Missing frames are interpolated linearly between the nearest real neighbours (held at the
    ends); the mask is False exactly there, so nothing filled passes for data.
    """
    positions = np.asarray(positions, dtype=np.int64)
    length = int(positions[-1]) + 1 if length is None else int(length)
    out = np.empty((length, *values.shape[1:]), dtype=np.float32)
    valid = np.zeros(length, dtype=bool)
    out[positions] = values
    valid[positions] = True
    after = np.searchsorted(positions, np.flatnonzero(~valid))  # index of the first real frame after each missing one
    for k, hi in zip(np.flatnonzero(~valid), after):
        lo = hi - 1
        if lo < 0:
            out[k] = values[hi]
        elif hi >= len(positions):
            out[k] = values[lo]
        else:
            w = (k - positions[lo]) / (positions[hi] - positions[lo])
            out[k] = (1.0 - w) * values[lo] + w * values[hi]
    return out, valid


def complete_numbered_frames(path: str | Path, frames: np.ndarray, numbers: Sequence[int], fill_gaps: bool,
                             notes: dict[str, Any]) -> tuple[np.ndarray, np.ndarray | None]:
    """Frames numbered ``numbers`` (sorted, unique) -> every frame from the first number to the last.

    Without gaps the frames come back unchanged (mask None). With gaps: ``fill_gaps`` fills them
    (:func:`place_frames`, counted in ``notes["interpolated_frames"]``), otherwise FormatError.
    """
    ids = np.asarray(numbers, dtype=np.int64)
    if len(ids) < 2 or bool((np.diff(ids) == 1).all()):
        return frames, None
    if not fill_gaps:
        raise gap_error(path, ids)
    placed, valid = place_frames(frames.reshape(len(frames), -1), ids - ids[0])
    notes["interpolated_frames"] = int((~valid).sum())
    notes["fill"] = "linear interpolation between the nearest captured frames"
    return placed.reshape((len(placed),) + frames.shape[1:]), valid


def fill_gaps_option(default: bool = False) -> FormatOption:
    """The ``fill_gaps`` option shared by the frame-numbered formats."""
    return FormatOption("fill_gaps", bool, default, "fill frames missing inside a sequence by linear interpolation (marked invalid in the "
                                                    "store's validity mask); else such a sequence is an error")


def open_npy(path: Path) -> np.ndarray:
    """Memory-map a ``.npy`` file (never unpickling object arrays); FormatError when it is unreadable."""
    try:
        if path.is_file() and path.stat().st_size == 0:
            raise FormatError(path, "empty file (0 bytes)")
        return np.load(path, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError, EOFError) as err:
        raise FormatError(path, f"unreadable .npy ({err})") from err


def vertices_option(default: int, topology: str) -> FormatOption:
    """The ``vertices`` option: the expected vertex count per frame (smaller only for reduced test meshes)."""
    return FormatOption(
        "vertices",
        int,
        default,
        f"expected vertex count per frame ({default} for {topology}; smaller only for reduced test meshes)",
        bounds=(1, 1_000_000),
    )


__all__ = ["complete_numbered_frames", "fill_gaps_option", "frame_gaps", "frame_number_notes", "gap_error", "load_sequence_audio", "open_npy", "place_frames", "vertices_option"]
