"""Synthetic UUDaMM tree: Maya Ray-rig take CSVs in the capture layout, with audio and control lists.

::

    <out>/RayControls.txt, RayControls2.txt          synthetic 88-control / 192-channel rig
    <out>/<date>/Session<S>/Take<T>/head_<a>/head_<a>_<start>-<end>-v2.csv   2-3 consecutive files per take
    <out>/<date>/Session<S>/Take<T>/head_<a>/head_<a>.wav                    the take's audio (48 kHz)

Rows are 192 comma-separated floats, one frame per line at 30 fps, no header, then ``#EOF``. The first
take of each actor also gets two decoys the reader must skip: a ``…-v2-60fps.csv`` export at 60 fps
and a ``head_<a>_<start>-<end>.csv`` without ``-v2``. Lower-face channels follow the audio; upper-face
channels move independently (:func:`fdtools.synth.rig_model.ray_channels`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from fdtools.audio.io import write_wav
from fdtools.formats.maya import MAYA_FPS
from fdtools.rigs.ray import EOF_MARKER, synthetic_ray_rig, write_ray_controls
from fdtools.synth.rig_model import RigStyle, ray_channels
from fdtools.synth.signals import SpeakerStyle, perform

FPS = MAYA_FPS
SAMPLE_RATE = 48_000
TAKES_PER_SESSION = 10
# FaceDiffuser's UUDaMM set: 2 actors x 2537 ten-second sequences.
# a quick sample by default; the release's size (2 actors x 2537 takes of about 10 s) with `--full`
DEFAULTS = dict(subjects=2, sentences=3, seconds=5.0, vertices=None, seed=0)
FULL = dict(subjects=2, sentences=2537, seconds=10.0, vertices=None, seed=0)


def _write_csv(path: Path, rows: np.ndarray) -> None:
    lines = [",".join(f"{v:.6f}" for v in row) for row in rows]
    path.write_text("\n".join(lines + [EOF_MARKER]) + "\n", encoding="utf-8")


def write(
    out: Path,
    *,
    subjects: int = 2,
    sentences: int = 2537,
    seconds: float = 10.0,
    vertices: int | None = None,
    seed: int = 0,
    decoys: bool = True,
    sample_rate: int = SAMPLE_RATE,
) -> dict[str, Any]:
    """Write ``subjects`` actors x ``sentences`` takes of ``seconds`` each under ``out``.

    ``vertices`` is ignored (rig format). Returns a summary of what was written.
    """
    if subjects < 1 or sentences < 1:
        raise ValueError("need at least one actor and one take")
    out = Path(out)
    rng = np.random.default_rng(seed)
    rig = synthetic_ray_rig()
    write_ray_controls(rig, out)
    takes: list[dict[str, Any]] = []
    for actor in range(1, subjects + 1):
        voice, rig_style = SpeakerStyle.random(rng), RigStyle.random(rng)
        date = f"2019-01-{actor:02d}"
        for index in range(sentences):
            session, take = index // TAKES_PER_SESSION + 1, index + 1
            folder = out / date / f"Session{session}" / f"Take{take}" / f"head_{actor}"
            folder.mkdir(parents=True, exist_ok=True)
            perf = perform(seconds, FPS, rng, voice, sample_rate=sample_rate)
            values = ray_channels(perf, rig, rig_style)
            n_frames = len(values)
            n_files = min(n_frames, 2 + index % 2)
            bounds = np.linspace(0, n_frames, n_files + 1).astype(int)
            files = []
            for a, b in zip(bounds[:-1], bounds[1:]):
                name = f"head_{actor}_{a}-{b - 1}-v2.csv"
                _write_csv(folder / name, values[a:b])
                files.append(name)
            write_wav(folder / f"head_{actor}.wav", perf.audio, sample_rate)
            if decoys and index == 0:
                doubled = np.repeat(values, 2, axis=0)  # what a 60 fps export of the take looks like
                _write_csv(folder / f"head_{actor}_0-{2 * n_frames - 1}-v2-60fps.csv", doubled)
                _write_csv(folder / f"head_{actor}_0-{n_frames - 1}.csv", values + 1.0)
            takes.append({"actor": actor, "name": f"actor{actor}_{date}_S{session}_T{take}", "frames": n_frames, "files": files})
    return {
        "format": "maya",
        "root": str(out),
        "actors": subjects,
        "takes": len(takes),
        "fps": FPS,
        "sample_rate": sample_rate,
        "channels": rig.n_channels,
        "controls": len(rig.controls),
        "sequences": takes,
    }
