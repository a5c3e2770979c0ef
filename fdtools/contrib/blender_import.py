"""Import an fdtools export into Blender: a glTF/GLB or a Live Link Face CSV, at its own frame rate.

Run it with Blender (it needs only Blender's own Python, not fdtools)::

    blender face.blend --background --python-exit-code 1 --python blender_import.py -- take.glb --mesh Face --save take.blend
    blender face.blend --python blender_import.py -- take.csv --mesh Face        # interactive: stays open

``python -m fdtools.contrib.blender_import --path`` prints where this file is installed.

What it does:

1. reads the clip's frame rate from the file (glTF ``asset.extras.fps``), else from the export's
   ``fdtools-export.json`` beside it, else ``--fps``; sets the scene to it (``render.fps`` and
   ``fps_base``, so 29.97 is 30/1.001) *before* importing, so every key lands on a scene frame;
2. glTF/GLB: imports it with Blender's glTF importer and takes the file's first animation (fdtools
   writes its clip first, also onto a ``--model``); CSV: reads the 52 blendshape columns and the
   rotation columns, one key per row at ``round((timecode - first) * fps)``;
3. with ``--mesh NAME``: binds the clip to that mesh's shape keys as one action, each curve on the
   key of the same name (exact, else the same spelling folded: ``eyeBlink_L`` = ``EyeBlinkLeft``),
   and removes the imported objects (``--keep-imported`` keeps them); without ``--mesh`` (glTF only)
   the imported mesh keeps the clip as its active action;
4. sets the scene's frame range to the clip's keys (frame 0 is time 0, as the importer places it),
   adds the ``.wav`` beside the file as a sound strip at frame 0 (``--no-audio`` leaves it out),
   and saves to ``--save`` if given.

It prints one line ``fdtools-blender-import: {json}`` (fps, frame range, action, keys bound and
names left unbound) and exits 1 with an ``error:`` line on bad input.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import re
import struct
import sys
from pathlib import Path
from typing import Any

SUMMARY_PREFIX = "fdtools-blender-import: "
_SIDES = {"l": "left", "r": "right"}


class ImportFailure(Exception):
    """Bad input: reported as one ``error:`` line."""


# ---- pure helpers (no bpy: tested in plain Python) ------------------------------------------------

def fold_name(name: str) -> str:
    """A name folded so spellings match: ``eyeBlink_L``, ``EyeBlinkLeft``, ``EYE_BLINK_LEFT`` -> ``eyeblinkleft``."""
    name = name.rsplit(".", 1)[-1]  # Maya-style node.attribute: the attribute
    parts = [p for p in re.split(r"[^A-Za-z0-9]+|(?<=[a-z0-9])(?=[A-Z])", name) if p]
    if len(parts) > 1 and parts[-1].lower() in _SIDES:
        parts[-1] = _SIDES[parts[-1].lower()]
    return "".join(parts).lower()


def match_names(sources: list[str], targets: list[str]) -> dict[str, str]:
    """Source channel -> target key name: exact, else the same folded spelling; each key takes one
    source (exact matches first, then sources in order), so a key is never driven twice."""
    folded: dict[str, str] = {}
    for target in targets:
        folded.setdefault(fold_name(target), target)
    matched: dict[str, str] = {s: s for s in sources if s in set(targets)}
    taken = set(matched.values())
    for source in sources:
        target = folded.get(fold_name(source))
        if source not in matched and target is not None and target not in taken:
            matched[source] = target
            taken.add(target)
    return {s: matched[s] for s in sources if s in matched}


def scene_rate(fps: float) -> tuple[int, float]:
    """Blender's (render.fps, render.fps_base) for a frame rate: 29.97 -> (30, 1.001), 25 -> (25, 1.0)."""
    if not (math.isfinite(fps) and 0 < fps <= 1000):
        raise ImportFailure(f"frame rate must be in (0, 1000], got {fps}")
    whole = max(1, round(fps))
    return whole, whole / fps


def gltf_json(path: Path) -> dict[str, Any]:
    """The JSON part of a .gltf or .glb file."""
    data = path.read_bytes()
    if path.suffix.lower() == ".glb":
        if len(data) < 20 or data[:4] != b"glTF":
            raise ImportFailure(f"{path}: not a GLB file (no glTF header)")
        length, kind = struct.unpack_from("<II", data, 12)
        if kind != 0x4E4F534A or 20 + length > len(data):
            raise ImportFailure(f"{path}: GLB without a JSON chunk")
        data = data[20:20 + length]
    try:
        doc = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ImportFailure(f"{path}: not glTF JSON ({err})") from None
    if not isinstance(doc, dict):
        raise ImportFailure(f"{path}: not glTF JSON (not an object)")
    return doc


def manifest_fps(path: Path) -> float | None:
    """The fps ``fdtools-export.json`` beside ``path`` records for it, if any."""
    manifest = path.parent / "fdtools-export.json"
    try:
        exports = json.loads(manifest.read_text(encoding="utf-8")).get("exports", {})
    except (OSError, ValueError, AttributeError):
        return None
    for report in exports.values() if isinstance(exports, dict) else []:
        for entry in report.get("sequences", []) if isinstance(report, dict) else []:
            if isinstance(entry, dict) and path.name in entry.get("files", []):
                return float(entry["fps"])
    return None


def clip_fps(path: Path, given: float | None) -> float:
    """The frame rate of the clip in ``path``: the file's own, the manifest's, else ``--fps``."""
    if given is not None:
        return float(given)
    if path.suffix.lower() in (".glb", ".gltf"):
        doc = gltf_json(path)
        for holder in [doc.get("asset", {})] + list(doc.get("animations", [])[:1]):
            extras = holder.get("extras") if isinstance(holder, dict) else None
            if isinstance(extras, dict) and isinstance(extras.get("fps"), (int, float)):
                return float(extras["fps"])
    fps = manifest_fps(path)
    if fps is None:
        raise ImportFailure(f"{path}: no frame rate in the file or an fdtools-export.json beside it; give --fps")
    return fps


def parse_timecode(text: str, timecode_fps: float) -> float:
    """Seconds of a Live Link Face timecode ``HH:MM:SS:FF.mmm`` (FF counts frames of ``timecode_fps``)."""
    fields = text.strip().split(":")
    if len(fields) != 4:
        raise ValueError(text)
    hours, minutes, seconds, frames = int(fields[0]), int(fields[1]), int(fields[2]), float(fields[3])
    return hours * 3600 + minutes * 60 + seconds + frames / timecode_fps


def read_livelink_csv(path: Path, fps: float, timecode_fps: float = 60.0) -> tuple[list[str], list[int], list[list[float]]]:
    """Channel names, scene frame of each row and the rows' values of a Live Link Face CSV."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as err:
        raise ImportFailure(f"{path}: cannot read ({err})") from None
    if not rows or len(rows[0]) < 3 or rows[0][0] != "Timecode" or rows[0][1].lower() != "blendshapecount":
        raise ImportFailure(f"{path}: not a Live Link Face CSV (the header must start Timecode,BlendshapeCount)")
    names = rows[0][2:]
    frames, values = [], []
    start = None
    for number, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        if len(row) != len(rows[0]):
            raise ImportFailure(f"{path}:{number}: {len(row)} fields, the header has {len(rows[0])}")
        try:
            seconds = parse_timecode(row[0], timecode_fps)
            numbers = [float(v) for v in row[2:]]
        except ValueError:
            raise ImportFailure(f"{path}:{number}: not a timecode and numbers") from None
        start = seconds if start is None else start
        frames.append(int(round((seconds - start) * fps)))
        values.append(numbers)
    if not frames:
        raise ImportFailure(f"{path}: no rows")
    return names, frames, values


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="blender --python blender_import.py --", description=__doc__.split("\n")[0])
    parser.add_argument("file", type=Path, help="an fdtools export: .glb, .gltf or a Live Link Face .csv")
    parser.add_argument("--mesh", help="bind the clip to this mesh object's shape keys (required for a CSV)")
    parser.add_argument("--fps", type=float, help="the clip's frame rate when neither the file nor fdtools-export.json has it")
    parser.add_argument("--timecode-fps", type=float, default=60.0, help="CSV: frame base of the timecodes' FF field (Live Link Face: 60)")
    parser.add_argument("--save", type=Path, help="save the .blend here")
    parser.add_argument("--keep-imported", action="store_true", help="with --mesh: keep the objects the glTF import created")
    parser.add_argument("--no-audio", action="store_true", help="do not add the .wav beside the file as a sound strip")
    return parser.parse_args(argv)


def script_argv(argv: list[str]) -> list[str]:
    """The arguments after Blender's ``--`` (all of them when run as plain Python)."""
    return argv[argv.index("--") + 1:] if "--" in argv else argv[1:]


# ---- Blender ------------------------------------------------------------------------------------

def _numpy_shim() -> None:
    # Debian's Blender 3.4 glTF importer uses np.bool, which numpy 1.24 removed (it is plain bool)
    import numpy as np

    if "bool" not in np.__dict__:
        np.bool = bool  # type: ignore[attr-defined]


def _shape_keys(obj: Any, where: str) -> Any:
    if obj is None or obj.type != "MESH" or obj.data.shape_keys is None:
        raise ImportFailure(f"{where}: --mesh must name a mesh object with shape keys")
    return obj.data.shape_keys


def _bind(bpy: Any, target: Any, name: str, curves: dict[str, tuple[list[float], list[float]]]) -> tuple[Any, dict[str, str], list[str]]:
    """One action on ``target``'s shape keys with a curve per matched channel: (action, matched, unbound)."""
    keys = _shape_keys(target, target.name)
    key_names = [k.name for k in keys.key_blocks][1:]  # [0] is the basis
    matched = match_names(list(curves), key_names)
    action = bpy.data.actions.new(name)
    for source, key in matched.items():
        frames, values = curves[source]
        curve = action.fcurves.new(data_path=f'key_blocks["{key}"].value')
        curve.keyframe_points.add(len(frames))
        curve.keyframe_points.foreach_set("co", [c for pair in zip(frames, values) for c in pair])
        for point in curve.keyframe_points:
            point.interpolation = "LINEAR"
        curve.update()
    if keys.animation_data is None:
        keys.animation_data_create()
    keys.animation_data.action = action
    return action, matched, [c for c in curves if c not in matched]


def _first_animation_curves(bpy: Any, objects: list[Any], animation: str) -> tuple[dict[str, tuple[list[float], list[float]]], list[Any]]:
    """The shape-key curves the glTF importer made for ``animation`` on the imported objects."""
    curves: dict[str, tuple[list[float], list[float]]] = {}
    actions = []
    for obj in objects:
        keys = obj.data.shape_keys if obj.type == "MESH" else None
        data = keys.animation_data if keys is not None else None
        if data is None:
            continue
        found = [s.action for t in data.nla_tracks if t.name == animation for s in t.strips if s.action]
        action = found[0] if found else data.action
        if action is None:
            continue
        actions.append((obj, action))
        for curve in action.fcurves:
            hit = re.fullmatch(r'key_blocks\["(.+)"\]\.value', curve.data_path)
            if hit and hit.group(1) not in curves:
                flat = [0.0] * (2 * len(curve.keyframe_points))
                curve.keyframe_points.foreach_get("co", flat)
                # keys sit at time * scene fps: on whole frames up to float32 rounding of the times
                frames = [float(round(f)) if abs(f - round(f)) < 1e-3 else f for f in flat[0::2]]
                curves[hit.group(1)] = (frames, flat[1::2])
    return curves, actions


def run(argv: list[str]) -> dict[str, Any]:
    try:
        import bpy
    except ImportError:
        raise ImportFailure("run this script with Blender: blender [scene.blend] --python blender_import.py -- FILE ...") from None

    args = parse_args(argv)
    path = args.file.resolve()
    if not path.is_file():
        raise ImportFailure(f"{args.file}: no such file")
    suffix = path.suffix.lower()
    if suffix not in (".glb", ".gltf", ".csv"):
        raise ImportFailure(f"{args.file}: expected a .glb, .gltf or Live Link Face .csv export")
    fps = clip_fps(path, args.fps)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = scene_rate(fps)
    target = None
    if args.mesh is not None:
        target = bpy.data.objects.get(args.mesh)
        _shape_keys(target, f"--mesh {args.mesh}")
    summary: dict[str, Any] = {"file": str(path), "fps": fps}
    if suffix == ".csv":
        if target is None:
            raise ImportFailure(f"{args.file}: a CSV holds only curves; give --mesh, the mesh whose shape keys they drive")
        names, frames, rows = read_livelink_csv(path, fps, args.timecode_fps)
        curves = {name: ([float(f) for f in frames], [row[i] for row in rows]) for i, name in enumerate(names)}
        action, matched, unbound = _bind(bpy, target, path.stem, curves)
    else:
        _numpy_shim()
        doc = gltf_json(path)
        animations = doc.get("animations") or []
        if not animations:
            raise ImportFailure(f"{args.file}: no animation in the file")
        animation = str(animations[0].get("name") or "")
        before = set(bpy.data.objects)
        bpy.ops.import_scene.gltf(filepath=str(path))
        imported = [o for o in bpy.data.objects if o not in before]
        curves, actions = _first_animation_curves(bpy, imported, animation)
        if not curves:
            raise ImportFailure(f"{args.file}: the first animation drives no morph targets")
        if target is not None:
            action, matched, unbound = _bind(bpy, target, animation or path.stem, curves)
            if not args.keep_imported:
                for obj in imported:
                    bpy.data.objects.remove(obj, do_unlink=True)
        else:
            for obj, first in actions:  # the importer already makes the first animation active; say so explicitly
                obj.data.shape_keys.animation_data.action = first
            action, matched, unbound = actions[0][1], {c: c for c in curves}, []
        frames = [f for f, _ in curves.values()][0]
    start, end = int(math.floor(min(frames))), int(math.ceil(max(frames)))
    scene.frame_start, scene.frame_end = start, max(end, start)
    wav = path.with_suffix(".wav")
    if wav.is_file() and not args.no_audio:
        if scene.sequence_editor is None:
            scene.sequence_editor_create()
        scene.sequence_editor.sequences.new_sound(wav.stem, str(wav), 1, start)
        summary["audio"] = str(wav)
    summary.update({"frame_start": scene.frame_start, "frame_end": scene.frame_end, "action": action.name,
                    "mesh": target.name if target is not None else None, "bound": matched, "unbound": unbound})
    if args.save is not None:
        bpy.ops.wm.save_as_mainfile(filepath=str(args.save.resolve()))
        summary["saved"] = str(args.save.resolve())
    return summary


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    if "--path" in argv and "bpy" not in sys.modules:  # plain Python: where is this script?
        print(Path(__file__).resolve())
        return 0
    try:
        summary = run(script_argv(argv))
    except ImportFailure as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(SUMMARY_PREFIX + json.dumps(summary))
    return 0


if __name__ == "__main__":
    code = main()
    if code:
        sys.exit(code)
