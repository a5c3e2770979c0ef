"""Synthetic Live Link Face takes: ``<out>/<performer>/S<slate>-<take>.csv`` + ``.wav`` (16 kHz).

The CSV has the exact 63-column header of a real export (formats.md section 7): ``Timecode``,
``BlendShapeCount`` (61), the 52 blendshapes in LLF order (JawRight before JawLeft, MouthRight before
MouthLeft) printed with 10 decimals, then the 9 head/eye rotations. Timecodes are wall-clock
``HH:MM:SS:FF.mmm`` on a 60-frame base; at 30 fps consecutive rows step ``FF`` by 2.

``variant`` writes the other layouts seen in the wild: ``"blendshapecount"`` spells the column
``BlendshapeCount``; ``"facediffuser51"`` writes FaceDiffuser's 51 alphabetical PascalCase columns
(no TongueOut, no rotations, ``BlendShapeCount`` = 51) with its ``HH:MM:SS:<seconds*60>`` timecode.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from fdtools.audio.io import write_wav
from fdtools.rigs.arkit import F51_ORDER, LLF_52, LLF_ROTATIONS, canonical_arkit_name, canonical_rotation_name
from fdtools.synth.rig_model import RigStyle, arkit_weights
from fdtools.synth.signals import SpeakerStyle, perform

SAMPLE_RATE = 16_000
VARIANTS = ("standard", "blendshapecount", "facediffuser51")
DEFAULTS = dict(subjects=1, sentences=2, seconds=5.0, vertices=None, seed=0)  # no release: captures are the user's own


def format_timecode(seconds_of_day: float, timecode_fps: float) -> str:
    """Seconds since midnight -> ``HH:MM:SS:FF.mmm`` (FF.mmm = the sub-second part x timecode_fps)."""
    whole = int(np.floor(seconds_of_day))
    frames = (seconds_of_day - whole) * timecode_fps
    h, m, s = whole // 3600 % 24, whole // 60 % 60, whole % 60
    return f"{h:02d}:{m:02d}:{s:02d}:{frames:06.3f}"


def write(
    out: Path,
    *,
    subjects: int = 1,
    sentences: int = 4,
    seconds: float = 60.0,
    vertices: int | None = None,
    seed: int = 0,
    fps: float = 30.0,
    timecode_fps: float = 60.0,
    variant: str = "standard",
) -> dict[str, Any]:
    """Write ``subjects`` performers x ``sentences`` takes under ``out``; returns a summary."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    out = Path(out)
    rng = np.random.default_rng(seed)
    if variant == "facediffuser51":
        header_values = [n[0].upper() + n[1:] for n in F51_ORDER]
        count_name = "BlendShapeCount"
    else:
        header_values = list(LLF_52) + list(LLF_ROTATIONS)
        count_name = "BlendshapeCount" if variant == "blendshapecount" else "BlendShapeCount"
    channels = [canonical_arkit_name(n) if n not in LLF_ROTATIONS else canonical_rotation_name(n) for n in header_values]
    header = ",".join(["Timecode", count_name, *header_values])
    written = []
    for performer in range(1, subjects + 1):
        voice, rig_style = SpeakerStyle.random(rng), RigStyle.random(rng)
        folder = out / f"performer{performer}"
        folder.mkdir(parents=True, exist_ok=True)
        for take in range(1, sentences + 1):
            stem = f"S{performer:02d}-{take:03d}"
            perf = perform(seconds, fps, rng, voice, sample_rate=SAMPLE_RATE)
            values = arkit_weights(perf, rig_style, channels)
            start = float(rng.uniform(8 * 3600, 18 * 3600))  # a wall-clock start time of day
            offset = float(rng.uniform(0.0, 0.9)) / timecode_fps  # the sub-frame phase of the capture clock
            lines = [header]
            for k, row in enumerate(values):
                t = start + offset + k / fps
                if variant == "facediffuser51":
                    timecode = format_timecode(k / fps, 60.0)  # FaceDiffuser starts at 00:00:00:00.000
                else:
                    timecode = format_timecode(t, timecode_fps)
                lines.append(",".join([timecode, str(len(header_values)), *(f"{v:.10f}" for v in row)]))
            (folder / f"{stem}.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
            write_wav(folder / f"{stem}.wav", perf.audio, SAMPLE_RATE)
            written.append({"file": f"performer{performer}/{stem}.csv", "rows": len(values)})
    return {
        "format": "livelink",
        "root": str(out),
        "variant": variant,
        "performers": subjects,
        "takes": len(written),
        "fps": fps,
        "timecode_fps": timecode_fps,
        "value_columns": len(header_values),
        "sample_rate": SAMPLE_RATE,
        "files": written,
    }
