"""Synthetic FACEGOOD-Audio2Face tree, byte-compatible with the release (Python-2 ``.npy`` headers included).

::

    <out>/wav/<take>.wav                    16 kHz mono 16-bit PCM
    <out>/bs_value/bs_value_<take>.npy      float64 (T, 116), T = floor(duration x 30), columns in 1015 order
    <out>/shirley_1015_bs_name.npy          the 116 names in column order (<U27)
    <out>/shirley_1119_bs_name.npy          the same names in FACEGOOD's other order

Like the release, only mouth and jaw controls move, as equal ``_l``/``_r`` pairs, following the audio
(:func:`fdtools.synth.signals.perform`): jaw opening drives ``mouth_stretch_c``, lip rounding the
``oh``/``pucker``/``funnel`` shapes, spread ``lipStretch``, closure ``press``. Eyes and brows stay at 0.
Takes are named as the release's (``1114_2_01``...); ``subjects`` is ignored (one voice, one rig).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from fdtools.audio.io import write_wav
from fdtools.rigs.facegood import FACEGOOD_1015, FACEGOOD_1119, FACEGOOD_FPS
from fdtools.synth.signals import SpeakerStyle, perform

SAMPLE_RATE = 16_000
DEFAULTS = dict(subjects=1, sentences=5, seconds=6.0, vertices=None, seed=0)
FULL = dict(subjects=1, sentences=5, seconds=111.8, vertices=None, seed=0)  # the five released takes, 559 s in all

# control -> (abstract mouth control, gain); both sides of a pair get the same curve
_LOADINGS: dict[str, tuple[str, float]] = {
    "mouth_stretch_c": ("jaw_open", 0.7),
    "tooth_d_d": ("jaw_open", 0.3),
    "mouth_lowerLipDepress": ("jaw_open", 0.35),
    "mouth_oh_c": ("lip_round", 0.85),
    "mouth_pucker": ("lip_round", 0.8),
    "mouth_funnel_d": ("lip_round", 0.65),
    "mouth_funnel_u": ("lip_round", 0.55),
    "mouth_lipStretch": ("lip_spread", 0.35),
    "mouth_upperLipRaise": ("lip_spread", 0.3),
    "mouth_press": ("lip_press", 0.55),
    "mouth_suck_u": ("lip_press", 0.45),
    "mouth_suck_d": ("lip_press", 0.28),
}


def python2_npy_bytes(array: np.ndarray) -> bytes:
    """``array`` as a version-1.0 ``.npy`` whose header spells the shape as Python 2 did (``(3295L, 116L)``)."""
    array = np.ascontiguousarray(array)
    descr = np.lib.format.dtype_to_descr(array.dtype)
    shape = "(" + "".join(f"{n}L, " for n in array.shape).rstrip(" ")
    shape = shape[:-1] + ("," if len(array.shape) == 1 else "") + ")"
    header = "{" + f"'descr': {descr!r}, 'fortran_order': False, 'shape': {shape}, " + "}"
    padding = 16 - (10 + len(header) + 1) % 16
    header += " " * (padding % 16) + "\n"
    return b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header.encode("latin1") + array.tobytes()


def _controls(perf, names: tuple[str, ...]) -> np.ndarray:
    values = np.zeros((perf.n_frames, len(names)), dtype=np.float64)
    for column, name in enumerate(names):
        stem = name[:-2] if name.endswith(("_l", "_r")) else name
        for key in (name, stem, stem[:-1]):  # "mouth_funnel_dl" -> "mouth_funnel_d"
            if key in _LOADINGS:
                control, gain = _LOADINGS[key]
                values[:, column] = np.clip(gain * perf.controls[control], 0.0, 1.0)
                break
    return values


def write(out: Path, *, subjects: int = 1, sentences: int = 5, seconds: float = 6.0, vertices: int | None = None,
          seed: int = 0) -> dict[str, Any]:
    """Write ``sentences`` takes of ``seconds`` each under ``out``; returns a summary of what was written."""
    if sentences < 1:
        raise ValueError("need at least one take")
    out = Path(out)
    rng = np.random.default_rng(seed)
    voice = SpeakerStyle.random(rng)
    (out / "bs_value").mkdir(parents=True, exist_ok=True)
    (out / "shirley_1015_bs_name.npy").write_bytes(python2_npy_bytes(np.array(FACEGOOD_1015, dtype="<U27")))
    (out / "shirley_1119_bs_name.npy").write_bytes(python2_npy_bytes(np.array(FACEGOOD_1119, dtype="<U27")))
    takes = []
    for index in range(sentences):
        take = f"1114_2_{index + 1:02d}"
        perf = perform(seconds, FACEGOOD_FPS, rng, voice, sample_rate=SAMPLE_RATE)
        values = _controls(perf, FACEGOOD_1015)
        (out / "bs_value" / f"bs_value_{take}.npy").write_bytes(python2_npy_bytes(values))
        write_wav(out / "wav" / f"{take}.wav", perf.audio, SAMPLE_RATE)
        takes.append({"name": take, "frames": len(values)})
    return {"format": "facegood", "root": str(out), "takes": len(takes), "fps": FACEGOOD_FPS, "sample_rate": SAMPLE_RATE,
            "channels": len(FACEGOOD_1015), "sequences": takes}
