"""Map the synthetic control curves of :func:`fdtools.synth.signals.perform` onto rig channels.

Two targets share the same abstract controls (jaw_open, lip_round, lip_spread, lip_press for the
mouth; blinks, brows and gaze for the upper face):

* :func:`arkit_weights` - ARKit blendshape weights in [0, 1]: mouth shapes follow the audio-driven
  controls with per-subject gains, eye/brow shapes follow the independent upper-face controls.
* :func:`ray_channels` - Maya Ray-rig channel values in rig units: each channel mixes the controls of
  its face region (lower face: audio-driven; upper face: independent) with fixed per-channel loadings,
  scaled to a few units for translations and degrees for rotations, around a per-channel rest offset.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fdtools.rigs.arkit import ARKIT_52, HEAD_EYE_ROTATIONS
from fdtools.rigs.ray import RayRig, control_group
from fdtools.synth.signals import MOUTH_CONTROLS, UPPER_CONTROLS, Performance


@dataclass(frozen=True)
class RigStyle:
    """Per-subject gains of the control -> channel mapping (subjects move their face differently)."""

    jaw: float = 1.0
    round: float = 1.0
    spread: float = 1.0
    press: float = 1.0
    asymmetry: float = 0.0  # > 0: the left side moves more
    smile_bias: float = 0.05
    brow: float = 1.0
    rest_scale: float = 1.0  # Ray rig: spread of the per-channel rest offsets

    @classmethod
    def random(cls, rng: np.random.Generator) -> "RigStyle":
        return cls(
            jaw=float(rng.uniform(0.8, 1.2)),
            round=float(rng.uniform(0.7, 1.3)),
            spread=float(rng.uniform(0.7, 1.3)),
            press=float(rng.uniform(0.7, 1.2)),
            asymmetry=float(rng.uniform(-0.1, 0.1)),
            smile_bias=float(rng.uniform(0.0, 0.12)),
            brow=float(rng.uniform(0.7, 1.3)),
            rest_scale=float(rng.uniform(0.8, 1.2)),
        )


def _pos(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0)


def arkit_weights(perf: Performance, style: RigStyle, names: Sequence[str] = ARKIT_52) -> np.ndarray:
    """(T, len(names)) float32 blendshape weights in [0, 1], columns in ``names`` order.

    ``names`` may also contain the nine head/eye rotations (small signed angles from gaze).
    """
    c = perf.controls
    jaw, rnd, spread, press = (c[k].astype(np.float64) for k in MOUTH_CONTROLS)
    blink_l, blink_r, brow, frown, gaze_x, gaze_y = (c[k].astype(np.float64) for k in UPPER_CONTROLS)
    left, right = 1.0 + style.asymmetry, 1.0 - style.asymmetry
    jaw, rnd, spread, press = jaw * style.jaw, rnd * style.round, spread * style.spread, press * style.press
    brow, frown = brow * style.brow, frown * style.brow
    smile = spread + style.smile_bias
    w = {
        # audio-driven mouth
        "jawOpen": jaw,
        "jawForward": 0.15 * rnd,
        "jawLeft": 0.08 * jaw * spread * left,
        "jawRight": 0.08 * jaw * press * right,
        "mouthClose": 0.3 * press * (1.0 - jaw),
        "mouthFunnel": 0.8 * rnd,
        "mouthPucker": rnd,
        "mouthLeft": 0.1 * _pos(spread - rnd) * left,
        "mouthRight": 0.1 * _pos(spread - rnd) * right,
        "mouthSmileLeft": smile * left,
        "mouthSmileRight": smile * right,
        "mouthFrownLeft": 0.15 * press * left,
        "mouthFrownRight": 0.15 * press * right,
        "mouthDimpleLeft": 0.25 * spread * left,
        "mouthDimpleRight": 0.25 * spread * right,
        "mouthStretchLeft": 0.5 * spread * left,
        "mouthStretchRight": 0.5 * spread * right,
        "mouthRollLower": 0.4 * press,
        "mouthRollUpper": 0.3 * press,
        "mouthShrugLower": 0.3 * press + 0.1 * rnd,
        "mouthShrugUpper": 0.2 * press,
        "mouthPressLeft": press * left,
        "mouthPressRight": press * right,
        "mouthLowerDownLeft": 0.45 * jaw * left,
        "mouthLowerDownRight": 0.45 * jaw * right,
        "mouthUpperUpLeft": 0.3 * spread * left,
        "mouthUpperUpRight": 0.3 * spread * right,
        "cheekPuff": 0.1 * press * rnd,
        "tongueOut": 0.05 * jaw**3,
        # independent upper face
        "eyeBlinkLeft": blink_l,
        "eyeBlinkRight": blink_r,
        "eyeSquintLeft": 0.2 * blink_l + 0.2 * frown,
        "eyeSquintRight": 0.2 * blink_r + 0.2 * frown,
        "eyeWideLeft": 0.3 * brow * (1.0 - blink_l),
        "eyeWideRight": 0.3 * brow * (1.0 - blink_r),
        # gaze_x > 0: looking towards the subject's left
        "eyeLookOutLeft": _pos(gaze_x),
        "eyeLookInRight": _pos(gaze_x),
        "eyeLookInLeft": _pos(-gaze_x),
        "eyeLookOutRight": _pos(-gaze_x),
        "eyeLookUpLeft": _pos(gaze_y),
        "eyeLookUpRight": _pos(gaze_y),
        "eyeLookDownLeft": _pos(-gaze_y),
        "eyeLookDownRight": _pos(-gaze_y),
        "browInnerUp": brow,
        "browOuterUpLeft": 0.8 * brow * left,
        "browOuterUpRight": 0.8 * brow * right,
        "browDownLeft": frown,
        "browDownRight": frown,
        "cheekSquintLeft": 0.3 * frown + 0.1 * blink_l,
        "cheekSquintRight": 0.3 * frown + 0.1 * blink_r,
        "noseSneerLeft": 0.4 * frown,
        "noseSneerRight": 0.4 * frown,
    }
    rotations = {
        "headYaw": 0.05 * gaze_x,
        "headPitch": -0.03 * gaze_y + 0.02 * jaw,
        "headRoll": 0.01 * (gaze_x * gaze_y),
        "leftEyeYaw": 0.3 * gaze_x,
        "leftEyePitch": -0.2 * gaze_y,
        "leftEyeRoll": 0.0 * gaze_x,
        "rightEyeYaw": 0.3 * gaze_x,
        "rightEyePitch": -0.2 * gaze_y,
        "rightEyeRoll": 0.0 * gaze_x,
    }
    columns = []
    for name in names:
        if name in w:
            columns.append(np.clip(w[name], 0.0, 1.0))
        elif name in HEAD_EYE_ROTATIONS:
            columns.append(np.clip(rotations[name], -1.0, 1.0))
        else:
            raise KeyError(f"no synthetic mapping for channel {name!r}")
    return np.stack(columns, axis=1).astype(np.float32)


def _channel_rng(name: str) -> np.random.Generator:
    """A generator fixed by the channel name, so every subject and take shares the rig's loadings."""
    return np.random.default_rng(zlib.crc32(name.encode("utf-8")))


def ray_channels(perf: Performance, rig: RayRig, style: RigStyle) -> np.ndarray:
    """(T, rig.n_channels) float32 Ray-rig values in rig units, columns in ``rig.channel_names`` order.

    Lower-face channels (lips, jaw, cheeks, nose) mix the audio-driven controls; upper-face channels
    (eyes, lids, brows) mix blinks, brows and gaze. Translations move by up to a few units, rotations
    by degrees; every channel sits on its own rest offset.
    """
    c = perf.controls
    mouth = np.stack([c[k] for k in MOUTH_CONTROLS], axis=1).astype(np.float64)
    mouth *= np.array([style.jaw, style.round, style.spread, style.press])
    upper = np.stack([c[k] for k in UPPER_CONTROLS], axis=1).astype(np.float64)
    upper[:, 2:4] *= style.brow
    columns = []
    for control, attrs in zip(rig.controls, rig.attributes):
        found = control_group(control)
        region, sub_group = found if found else ("upper_face", "other")
        side = 1.0 + style.asymmetry * (1 if "_lf_" in control else -1 if "_rt_" in control else 0)
        for attribute in attrs:
            name = f"{control}.{attribute}"
            rng = _channel_rng(name)
            rotation = attribute.startswith("rotate")
            scale = 12.0 if rotation else 1.5
            rest = rng.normal(0.0, 4.0 if rotation else 1.0) * style.rest_scale
            if region == "mouth":
                loading = rng.normal(0.0, 1.0, mouth.shape[1])
                if sub_group == "jaw" and attribute == "rotateX":
                    loading = np.array([1.5, 0.0, 0.0, -0.2])  # the jaw hinge opens with jaw_open
                value = mouth @ loading
            else:
                loading = rng.normal(0.0, 1.0, upper.shape[1])
                value = upper @ loading
            columns.append(rest + side * scale * value)
    return np.stack(columns, axis=1).astype(np.float32)
