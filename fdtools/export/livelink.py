"""Live Link Face CSV: the exact 63-column header and order the iPhone app writes.

``Timecode,BlendShapeCount,<52 PascalCase blendshapes in LLF order>,<9 rotations>``; one row per
frame, ``BlendShapeCount`` = 61, values printed with 10 decimals as the app does. A take ingested
from a capture keeps the capture's spelling of that column (app versions write ``BlendShapeCount``
or ``BlendshapeCount``). Blendshape columns are clamped to [0, 1], the range the app writes (option
``clamp``, default on; predictions overshoot a little): the count of values clamped below 0 and
above 1 goes into the sequence's report entry. The rotation columns keep their own range. The timecode is
``HH:MM:SS:FF.mmm`` where ``FF.mmm`` counts frames of a ``timecode_fps`` base (default 60, the app's
timecode rate, so 30 fps rows step ``FF`` by 2 as in a real capture; the reader assumes the same
base). Frame i gets the time ``start + i / fps``, or, with ``timing="auto"`` (the default) and a
sequence that kept its capture timestamps (an ingested take), ``start + timestamp[i]``, so a
capture's own timecodes come back; frames ingest filled for dropped rows (validity 0) are then
left out, so the dropped rows stay dropped. ``start`` is the capture's start timecode when the store kept
it, else 00:00:00:00.000.

Channels are matched by canonical ARKit name, so any ARKit-named dataset exports (BEAT's 51,
camelCase or PascalCase). LLF columns the dataset lacks (BEAT has no tongueOut and no rotations)
are written as 0 and listed in the report; channels that are not ARKit names are an error: retarget
them first.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from fdtools.errors import ConfigError
from fdtools.export.common import ExportInfo, SequenceFiles, atomic_file, file_stem, require_kind, write_audio_beside
from fdtools.rigs.arkit import LLF_52, LLF_VALUE_COLUMNS, canonicalize_names

COUNT_HEADER = "BlendShapeCount"  # the current app's spelling
HEADER = ("Timecode", COUNT_HEADER, *LLF_VALUE_COLUMNS)
N_BLENDSHAPE_COLUMNS = len(LLF_52)  # the value columns before the rotations
BLENDSHAPE_COUNT = len(LLF_VALUE_COLUMNS)  # 61
ROWS_PER_BLOCK = 4096


def column_index(info: ExportInfo) -> tuple[np.ndarray, list[str]]:
    """For each LLF value column, the dataset column feeding it (-1: none); and the LLF columns missing."""
    names = list(info.channel_names or [])
    canonical, unknown = canonicalize_names(names, rotations=True)
    if unknown:
        shown = ", ".join(unknown[:8]) + (" ..." if len(unknown) > 8 else "")
        raise ConfigError(f"{info.store}/{info.dataset}: channels {shown} are not ARKit blendshapes or rotations; "
                          "retarget to ARKit first (fdtools retarget apply ... --map <map to arkit52>)")
    llf_canonical, _ = canonicalize_names(list(LLF_VALUE_COLUMNS), rotations=True)
    position = {c: i for i, c in enumerate(canonical)}
    index = np.array([position.get(c, -1) for c in llf_canonical], dtype=np.int64)
    missing = [col for col, i in zip(LLF_VALUE_COLUMNS, index) if i < 0]
    return index, missing


def format_timecode(seconds: float, timecode_fps: int) -> str:
    """``HH:MM:SS:FF.mmm`` for a time of day in seconds (``FF.mmm`` in frames of ``timecode_fps``)."""
    millis = int(round(seconds * timecode_fps * 1000))
    per_second = timecode_fps * 1000
    whole, rest = divmod(millis, per_second)
    hours, minutes, secs = (whole // 3600) % 24, (whole // 60) % 60, whole % 60
    return f"{hours:02d}:{minutes:02d}:{secs:02d}:{rest / 1000:06.3f}"


def count_header_of(seq: Any) -> str:
    """The BlendShapeCount column's spelling: the capture's own when the store kept it, else the app's current one."""
    kept = seq.notes.get("blendshape_count_header")
    return kept if isinstance(kept, str) and kept.lower() == COUNT_HEADER.lower() else COUNT_HEADER


def export_livelink(seq: Any, info: ExportInfo, out_dir: Path, options: dict[str, Any]) -> list[Path]:
    require_kind(info, "rig", "livelink")
    timecode_fps = options.get("timecode_fps", 60)
    if not (float(timecode_fps) > 0 and float(timecode_fps) == int(timecode_fps)):
        raise ConfigError(f"livelink: timecode fps must be a positive whole number, got {timecode_fps}")
    timecode_fps = int(timecode_fps)
    index, _ = column_index(info)
    start = seq.notes.get("timecode_start_s") if options.get("keep_start", True) else None
    start = float(start) if isinstance(start, (int, float)) and math.isfinite(start) else 0.0
    timing = options.get("timing", "auto")
    if timing not in ("auto", "uniform"):
        raise ConfigError(f"livelink: timing must be auto or uniform, got {timing!r}")
    stamps = seq.timestamps if timing == "auto" else None
    captured = stamps is not None and bool(np.isfinite(stamps).all())
    if not captured:
        stamps = np.arange(seq.n_frames, dtype=np.float64) / seq.fps
    # with the capture's own timecodes, frames ingest filled (dropped rows) are left out again
    keep = seq.valid.astype(bool) if captured else np.ones(seq.n_frames, bool)
    clamp = bool(options.get("clamp", True))
    below = above = 0
    path = out_dir / f"{file_stem(seq.name)}.csv"
    with atomic_file(path) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(",".join((HEADER[0], count_header_of(seq), *HEADER[2:])) + "\n")
            for block_start in range(0, seq.n_frames, ROWS_PER_BLOCK):
                block = seq.read_frames(block_start, block_start + ROWS_PER_BLOCK).astype(np.float64)
                values = np.where(index[None, :] >= 0, block[:, np.maximum(index, 0)], 0.0)
                if clamp:  # only the blendshape columns: rotations keep their own range
                    shapes = values[keep[block_start:block_start + len(values)], :N_BLENDSHAPE_COLUMNS]
                    below += int((shapes < 0).sum())
                    above += int((shapes > 1).sum())
                    np.clip(values[:, :N_BLENDSHAPE_COLUMNS], 0.0, 1.0, out=values[:, :N_BLENDSHAPE_COLUMNS])
                lines = []
                for k, row in enumerate(values):
                    if not keep[block_start + k]:
                        continue
                    stamp = format_timecode(start + float(stamps[block_start + k]), timecode_fps)
                    lines.append(f"{stamp},{BLENDSHAPE_COUNT}," + ",".join(f"{v:.10f}" for v in row))
                fh.write("".join(line + "\n" for line in lines))
    audio = write_audio_beside(seq, path.with_suffix(".wav"))
    return SequenceFiles([path] + ([audio] if audio else []), {"clamped": {"below": below, "above": above}} if clamp else None)
