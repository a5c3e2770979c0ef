"""Maya: keyed curves in the ASCII ``.anim`` format (animImportExport), and the Ray-rig control CSV.

``.anim``: one ``anim`` block per channel, one linear key per frame starting at frame 1 (as
FaceDiffuser's Maya import keys), ``timeUnit`` from the fps (game 15, film 24, pal 25, ntsc 30,
show 48, palf 50, ntscf 60, else ``<n>fps`` for the other rates Maya has: 2 ... 6000). A rate Maya
has no unit for - the NTSC rates 23.976, 29.97, 47.952 and 59.94 among them, since Maya's ``ntsc``
and ``ntscf`` are exactly 30 and 60 - is resampled (linear) to the nearest Maya rate (59.94 to 60
``ntscf``, 29.97 to 30 ``ntsc``), so the keys stay in time with the audio; the export report says so.

What each channel keys:

* a ``control.attribute`` channel (the Ray rig) keys that attribute of that node (``translateX`` ->
  ``translate.translateX``, output ``linear``; rotations ``angular`` in degrees);
* an ARKit head or eye rotation (``headYaw`` ... ``rightEyeRoll``) keys a rotate attribute of a
  transform - ``head``, ``leftEye`` or ``rightEye`` (yaw -> ``rotateY``, pitch -> ``rotateX``,
  roll -> ``rotateZ``, Maya's Y-up axes) - with the value taken as radians and written in degrees;
* any other channel (ARKit weights) keys the same-named alias of a blendShape node (option
  ``maya_node``, default ``blendShape1``), output ``unitless``.

Import it in Maya with File > Import (animImportExport plug-in) onto the rig. Channel and node names
must be Maya names (letters, digits, ``_``; ``:`` for namespaces), else the export stops with a
one-line error before writing.

Control CSV (``maya-csv``): one header-less row of comma-separated values per frame in channel
order and a final ``#EOF`` line, as the UUDaMM take files and FaceDiffuser's predictions that its
``maya_damm_import.py`` keys onto the Ray rig; for ``control.attribute`` channels the matching
``RayControls.txt`` / ``RayControls2.txt`` are written beside it, for any other channels (ARKit)
``channels.txt``: the column names, one per line (a text list ``fdtools retarget`` reads too).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from fdtools.errors import ConfigError
from fdtools.export.common import ExportInfo, SequenceFiles, atomic_file, file_stem, require_kind, write_audio_beside
from fdtools.rigs.arkit import canonicalize_names
from fdtools.rigs.ray import EOF_MARKER, RayRig, format_ray_controls

MAYA_TIME_UNITS = {15.0: "game", 24.0: "film", 25.0: "pal", 30.0: "ntsc", 48.0: "show", 50.0: "palf", 60.0: "ntscf"}
# the other rates Maya has a time unit for, written "<n>fps"
MAYA_FPS_UNITS = (2, 3, 4, 5, 6, 8, 10, 12, 16, 20, 40, 75, 80, 100, 120, 125, 150, 200, 240, 250, 300, 375, 400, 500, 600,
                  750, 1200, 1500, 2000, 3000, 6000)
MAYA_RATES = tuple(sorted({*MAYA_TIME_UNITS, *map(float, MAYA_FPS_UNITS)}))
CHANNEL_LIST = "channels.txt"
# ARKit head / eye rotations: the transform node and rotate axis they key (Y up: yaw about Y)
ROTATION_NODES = {"head": "head", "leftEye": "leftEye", "rightEye": "rightEye"}
ROTATION_AXES = {"Yaw": "rotateY", "Pitch": "rotateX", "Roll": "rotateZ"}
_COMPOUND = {"translate": "translate", "rotate": "rotate", "scale": "scale"}
_MAYA_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(:[A-Za-z_][A-Za-z0-9_]*)*")
ROWS_PER_BLOCK = 4096


def maya_rate(fps: float) -> float:
    """The Maya frame rate an animation at ``fps`` is keyed at: ``fps`` itself when Maya has a unit for it,
    else the nearest rate it has (by ratio: 59.94 -> 60, 29.97 -> 30)."""
    fps = float(fps)
    if not (math.isfinite(fps) and fps > 0):
        raise ConfigError(f"maya: frame rate must be a positive number, got {fps}")
    for rate in MAYA_RATES:
        if abs(rate - fps) <= 1e-9 * rate:
            return rate
    return min(MAYA_RATES, key=lambda rate: abs(math.log(rate / fps)))


def maya_time_unit(fps: float) -> str:
    """Maya's ``timeUnit`` for one of :data:`MAYA_RATES`; a ConfigError for any other rate."""
    rate = maya_rate(fps)
    if abs(rate - float(fps)) > 1e-9 * rate:
        raise ConfigError(f"maya: no time unit for {float(fps):g} fps (nearest: {rate:g} fps; the export resamples to it)")
    return MAYA_TIME_UNITS.get(rate) or f"{int(rate)}fps"


def resample_note(fps: float) -> str | None:
    """What the report says when ``fps`` is resampled for Maya; None when Maya has its rate."""
    rate = maya_rate(fps)
    if abs(rate - float(fps)) <= 1e-9 * rate:
        return None
    return (f"maya: {float(fps):g} fps has no Maya time unit (Maya's ntsc / ntscf are exactly 30 / 60): keys resampled "
            f"(linear) to {rate:g} fps, timeUnit {maya_time_unit(rate)}, so they stay in time with the audio")


def resample_to(frames: np.ndarray, fps: float, rate: float) -> np.ndarray:
    """Frames at ``rate``: frame k at k / rate seconds, linear between the stored frames (the last held);
    ``round(T * rate / fps)`` of them, so the clip keeps its duration."""
    count = max(1, int(round(len(frames) * rate / fps)))
    position = np.minimum(np.arange(count) * (fps / rate), len(frames) - 1)
    lower = np.floor(position).astype(np.int64)
    upper = np.minimum(lower + 1, len(frames) - 1)
    weight = (position - lower)[:, None]
    return (frames[lower] * (1.0 - weight) + frames[upper] * weight).astype(np.float64)


def _check_name(name: str, what: str) -> None:
    if not _MAYA_NAME.fullmatch(name):
        raise ConfigError(f"maya: {what} {name!r} is not a Maya name (letters, digits, '_', ':' for a namespace); "
                          "retarget or rename the channels first")


def _rotation(channel: str) -> tuple[str, str] | None:
    """(transform node, rotate attribute) of an ARKit head / eye rotation channel, else None."""
    canonical, _ = canonicalize_names([channel], rotations=True)
    name = canonical[0]
    for prefix, node in ROTATION_NODES.items():
        for word, attribute in ROTATION_AXES.items():
            if name == f"{prefix}{word}":
                return node, attribute
    return None


def _attribute(channel: str, node_default: str, namespace: str | None) -> tuple[str, str, str, str, float]:
    """(node, full attribute name, leaf attribute name, output type, value scale) of a channel."""
    def named(node: str) -> str:
        return f"{namespace}:{node}" if namespace and ":" not in node else node

    if "." in channel:
        node, leaf = channel.rsplit(".", 1)
        _check_name(node, "node")
        _check_name(leaf, "attribute")
        for prefix, compound in _COMPOUND.items():
            if leaf.startswith(prefix) and leaf[len(prefix):] in ("X", "Y", "Z"):
                output = "angular" if prefix == "rotate" else "linear" if prefix == "translate" else "unitless"
                return named(node), f"{compound}.{leaf}", leaf, output, 1.0
        return named(node), leaf, leaf, "unitless", 1.0
    rotation = _rotation(channel)
    if rotation is not None:
        node, leaf = rotation
        return named(node), f"rotate.{leaf}", leaf, "angular", 180.0 / math.pi
    _check_name(channel, "channel")
    return node_default, channel, channel, "unitless", 1.0


def anim_channels(info: ExportInfo, options: dict[str, Any]) -> list[tuple[str, str, str, str, float]]:
    """What each channel keys (see :func:`_attribute`); a one-line ConfigError for a name Maya cannot hold."""
    namespace = options.get("maya_namespace", info.extra.get("rig_namespace"))
    if namespace:
        _check_name(str(namespace), "namespace")
    node_default = options.get("maya_node") or "blendShape1"
    _check_name(node_default, "--maya-node")
    return [_attribute(c, node_default, namespace) for c in info.channel_names or []]


def export_maya_anim(seq: Any, info: ExportInfo, out_dir: Path, options: dict[str, Any]) -> list[Path]:
    require_kind(info, "rig", "maya")
    channels = anim_channels(info, options)
    rate = maya_rate(seq.fps)
    frames = np.asarray(seq.frames, np.float64)
    if rate != float(seq.fps):
        frames = resample_to(frames, float(seq.fps), rate)
    path = out_dir / f"{file_stem(seq.name)}.anim"
    first, last = 1, len(frames)
    per_node: dict[str, int] = {}
    with atomic_file(path) as tmp:
        with open(tmp, "w", encoding="ascii", newline="\n") as fh:
            fh.write(f"animVersion 1.1;\nmayaVersion 2022;\ntimeUnit {maya_time_unit(rate)};\nlinearUnit cm;\nangularUnit deg;\n"
                     f"startTime {first};\nendTime {last};\n")
            for column, (node, full, leaf, output, scale) in enumerate(channels):
                index = per_node.get(node, 0)
                per_node[node] = index + 1
                keys = "\n".join(f"      {first + k} {float(v) * scale:.9g} linear linear 1 1 0;" for k, v in enumerate(frames[:, column]))
                fh.write(f"anim {full} {leaf} {node} 0 0 {index};\nanimData {{\n  input time;\n  output {output};\n  weighted 0;\n"
                         f"  preInfinity constant;\n  postInfinity constant;\n  keys {{\n{keys}\n  }}\n}}\n")
    audio = write_audio_beside(seq, path.with_suffix(".wav"))
    resampled = {"maya_fps": rate, "maya_keys": len(frames)} if rate != float(seq.fps) else None
    return SequenceFiles([path] + ([audio] if audio else []), resampled)


def ray_rig_of(names: list[str], namespace: str | None) -> RayRig | None:
    """The control lists behind ``control.attribute`` names (controls in first-seen order), or None."""
    if not names or not all("." in n for n in names):
        return None
    attributes: dict[str, list[str]] = {}
    for name in names:
        control, attribute = name.rsplit(".", 1)
        attributes.setdefault(control, []).append(attribute)
    rig = RayRig(controls=tuple(attributes), attributes=tuple(tuple(a) for a in attributes.values()), namespace=namespace)
    return rig if rig.channel_names == names else None  # a control's attributes must be contiguous


def export_maya_csv(seq: Any, info: ExportInfo, out_dir: Path, options: dict[str, Any]) -> list[Path]:
    require_kind(info, "rig", "maya-csv")
    path = out_dir / f"{file_stem(seq.name)}.csv"
    with atomic_file(path) as tmp:
        with open(tmp, "w", encoding="ascii", newline="\n") as fh:
            for start in range(0, seq.n_frames, ROWS_PER_BLOCK):
                block = seq.read_frames(start, start + ROWS_PER_BLOCK)
                np.savetxt(fh, block, fmt="%.9g", delimiter=",")
            fh.write(EOF_MARKER)
    files = [path]
    names = list(info.channel_names or [])
    rig = ray_rig_of(names, options.get("maya_namespace", info.extra.get("rig_namespace")))
    if rig is not None:
        controls, attributes = format_ray_controls(rig)
        lists = (("RayControls.txt", controls), ("RayControls2.txt", attributes))
    else:  # ARKit or other names: the columns' names, one per line
        lists = ((CHANNEL_LIST, "".join(f"{n}\n" for n in names)),)
    if names:
        for name, text in lists:
            target = out_dir / name
            with atomic_file(target) as tmp:
                tmp.write_text(text, encoding="utf-8")
            files.append(target)
    audio = write_audio_beside(seq, path.with_suffix(".wav"))
    return files + ([audio] if audio else [])
