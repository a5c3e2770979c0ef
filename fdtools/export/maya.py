"""Maya: keyed curves in the ASCII ``.anim`` format (animImportExport), and the Ray-rig control CSV.

``.anim``: one ``anim`` block per channel, one linear key per frame starting at frame 1 (as
FaceDiffuser's Maya import keys), ``timeUnit`` from the fps (film 24, pal 25, ntsc 30, show 48,
palf 50, ntscf 60, else ``<n>fps``). A ``control.attribute`` channel (the Ray rig) keys that
attribute of that node (``translateX`` -> ``translate.translateX``, output ``linear``; rotations
``angular`` in degrees); any other channel (ARKit weights) keys the same-named alias of a
blendShape node (option ``maya_node``, default ``blendShape1``), output ``unitless``. Import it in
Maya with File > Import (animImportExport plug-in) onto the rig.

Control CSV (``maya-csv``): one header-less row of comma-separated values per frame in channel
order and a final ``#EOF`` line, as the UUDaMM take files and FaceDiffuser's predictions that its
``maya_damm_import.py`` keys onto the Ray rig; for ``control.attribute`` channels the matching
``RayControls.txt`` / ``RayControls2.txt`` are written beside it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from fdtools.export.common import ExportInfo, atomic_file, file_stem, require_kind, write_audio_beside
from fdtools.rigs.ray import EOF_MARKER, RayRig, format_ray_controls

MAYA_TIME_UNITS = {15.0: "game", 24.0: "film", 25.0: "pal", 30.0: "ntsc", 48.0: "show", 50.0: "palf", 60.0: "ntscf"}
_COMPOUND = {"translate": "translate", "rotate": "rotate", "scale": "scale"}
ROWS_PER_BLOCK = 4096


def maya_time_unit(fps: float) -> str:
    if float(fps) in MAYA_TIME_UNITS:
        return MAYA_TIME_UNITS[float(fps)]
    if float(fps) == int(fps):
        return f"{int(fps)}fps"
    raise ValueError(f"Maya has no time unit for {fps} fps")


def _attribute(channel: str, node_default: str, namespace: str | None) -> tuple[str, str, str, str]:
    """(node, full attribute name, leaf attribute name, output type) of a channel."""
    if "." in channel:
        node, leaf = channel.rsplit(".", 1)
        node = f"{namespace}:{node}" if namespace and ":" not in node else node
        for prefix, compound in _COMPOUND.items():
            if leaf.startswith(prefix) and leaf[len(prefix):] in ("X", "Y", "Z"):
                output = "angular" if prefix == "rotate" else "linear" if prefix == "translate" else "unitless"
                return node, f"{compound}.{leaf}", leaf, output
        return node, leaf, leaf, "unitless"
    return node_default, channel, channel, "unitless"


def export_maya_anim(seq: Any, info: ExportInfo, out_dir: Path, options: dict[str, Any]) -> list[Path]:
    require_kind(info, "rig", "maya")
    names = list(info.channel_names or [])
    namespace = options.get("maya_namespace", info.extra.get("rig_namespace"))
    node_default = options.get("maya_node") or "blendShape1"
    frames = seq.frames
    path = out_dir / f"{file_stem(seq.name)}.anim"
    first, last = 1, seq.n_frames
    channels = [_attribute(c, node_default, namespace) for c in names]
    per_node: dict[str, int] = {}
    with atomic_file(path) as tmp:
        with open(tmp, "w", encoding="ascii", newline="\n") as fh:
            fh.write(f"animVersion 1.1;\nmayaVersion 2022;\ntimeUnit {maya_time_unit(seq.fps)};\nlinearUnit cm;\nangularUnit deg;\n"
                     f"startTime {first};\nendTime {last};\n")
            for column, (node, full, leaf, output) in enumerate(channels):
                index = per_node.get(node, 0)
                per_node[node] = index + 1
                keys = "\n".join(f"      {first + k} {float(v):.9g} linear linear 1 1 0;" for k, v in enumerate(frames[:, column]))
                fh.write(f"anim {full} {leaf} {node} 0 0 {index};\nanimData {{\n  input time;\n  output {output};\n  weighted 0;\n"
                         f"  preInfinity constant;\n  postInfinity constant;\n  keys {{\n{keys}\n  }}\n}}\n")
    audio = write_audio_beside(seq, path.with_suffix(".wav"))
    return [path] + ([audio] if audio else [])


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
    rig = ray_rig_of(list(info.channel_names or []), options.get("maya_namespace", info.extra.get("rig_namespace")))
    if rig is not None:
        controls, attributes = format_ray_controls(rig)
        for name, text in (("RayControls.txt", controls), ("RayControls2.txt", attributes)):
            target = out_dir / name
            with atomic_file(target) as tmp:
                tmp.write_text(text, encoding="utf-8")
            files.append(target)
    audio = write_audio_beside(seq, path.with_suffix(".wav"))
    return files + ([audio] if audio else [])
