"""fdtools/contrib/blender_import.py: its pure helpers in plain Python, and the script itself in a
headless Blender (Debian's ``blender``; skipped where it is not installed)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fdtools import open_store
from fdtools.contrib import blender_import as bi
from fdtools.export import export_dataset
from fdtools.export.timing import resample_frames, resample_positions
from tests.consumers import BLENDER
from tests.store_factory import one_rig_sequence, rig_description, write_toy
from tests.test_export import write_two_mesh_model

SCRIPT = Path(bi.__file__)
slow = pytest.mark.slow
needs_blender = pytest.mark.skipif(BLENDER is None, reason="Blender is not installed (Debian package 'blender', `make system-deps`)")

# an empty scene with one mesh "Face" whose shape keys use other spellings of the channels
FACE = """
import bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
mesh = bpy.data.meshes.new("Face")
mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
obj = bpy.data.objects.new("Face", mesh)
bpy.context.scene.collection.objects.link(obj)
obj.shape_key_add(name="Basis")
for name in ["jaw_open", "eyeBlink_L", "cheekPuff"]:
    obj.shape_key_add(name=name)
"""

DUMP = """
import bpy, json, sys
scene = bpy.context.scene
out = {"fps": scene.render.fps, "fps_base": scene.render.fps_base, "range": [scene.frame_start, scene.frame_end],
       "objects": sorted(o.name for o in bpy.data.objects), "sounds": [s.sound.filepath for s in scene.sequence_editor.sequences]
       if scene.sequence_editor else [], "actions": {}}
for obj in bpy.data.objects:
    keys = obj.data.shape_keys if obj.type == "MESH" else None
    if keys is None or keys.animation_data is None or keys.animation_data.action is None:
        continue
    action = keys.animation_data.action
    frames = range(scene.frame_start, scene.frame_end + 1)
    out["actions"][obj.name] = {"name": action.name, "curves": {c.data_path.split('"')[1]: [c.evaluate(f) for f in frames]
                                for c in action.fcurves},
                                "keys": {c.data_path.split('"')[1]: [p.co[0] for p in c.keyframe_points] for c in action.fcurves}}
print("DUMP " + json.dumps(out))
"""


def blender(*args: str, timeout: int = 180) -> subprocess.CompletedProcess:
    return subprocess.run([BLENDER, "--background", "--factory-startup", "--python-exit-code", "1", *args],
                          capture_output=True, text=True, timeout=timeout)


def import_and_dump(*script_args: str, blend: Path | None = None, scene: str = FACE) -> tuple[dict, dict]:
    """Run the script in a headless Blender on ``scene`` (Python that builds it), then report the scene:
    the live one, or the ``blend`` file the script saved, reopened. Returns (script summary, scene)."""
    result = blender("--python-expr", scene, "--python", str(SCRIPT), "--python-expr", DUMP, "--", *script_args)
    summary = summary_of(result)
    if blend is not None:
        result = blender(str(blend), "--python-expr", DUMP)
        assert result.returncode == 0, result.stderr[-2000:]
    return summary, json.loads(next(line for line in result.stdout.splitlines() if line.startswith("DUMP "))[5:])


def summary_of(result: subprocess.CompletedProcess) -> dict:
    assert result.returncode == 0, (result.stdout[-2000:], result.stderr[-2000:])
    return json.loads(next(line for line in result.stdout.splitlines() if line.startswith(bi.SUMMARY_PREFIX))[len(bi.SUMMARY_PREFIX):])


# ---- plain Python -------------------------------------------------------------------------------

def test_names_fold_to_one_spelling_and_each_key_takes_one_source():
    assert {bi.fold_name(n) for n in ("eyeBlink_L", "EyeBlinkLeft", "EYE_BLINK_LEFT", "blendShape1.eyeBlinkLeft")} == {"eyeblinkleft"}
    assert bi.fold_name("eyeBlink_R") != bi.fold_name("eyeBlink_L")
    matched = bi.match_names(["Jaw_Open", "jawOpen", "EyeBlinkLeft", "tongueOut"], ["jawOpen", "eyeBlink_L"])
    assert matched == {"jawOpen": "jawOpen", "EyeBlinkLeft": "eyeBlink_L"}  # the exact name wins the jaw key


def test_scene_rate_fps_from_file_manifest_or_option(tmp_path):
    assert bi.scene_rate(25.0) == (25, 1.0)
    fps, base = bi.scene_rate(30000 / 1001)
    assert fps == 30 and base == pytest.approx(1.001)
    with pytest.raises(bi.ImportFailure, match="frame rate must be in"):
        bi.scene_rate(0)
    store = tmp_path / "rig.zarr"
    write_toy(store, "toy", rig_description(), n=1)
    ds = open_store(store)["toy"]
    export_dataset(ds, "glb", tmp_path / "glb", options={"fps": 24})
    export_dataset(ds, "livelink", tmp_path / "csv")
    name = ds.sequences[0]
    assert bi.clip_fps(tmp_path / "glb" / f"{name}.glb", None) == 24.0  # asset.extras
    assert bi.clip_fps(tmp_path / "csv" / f"{name}.csv", None) == 60.0  # fdtools-export.json
    assert bi.clip_fps(tmp_path / "csv" / f"{name}.csv", 50.0) == 50.0
    (tmp_path / "lone.csv").write_text("Timecode,BlendshapeCount,EyeBlinkLeft\n")
    with pytest.raises(bi.ImportFailure, match="lone.csv: no frame rate .* give --fps"):
        bi.clip_fps(tmp_path / "lone.csv", None)
    (tmp_path / "bad.glb").write_bytes(b"not a glb at all, really")
    with pytest.raises(bi.ImportFailure, match="bad.glb: not a GLB file"):
        bi.clip_fps(tmp_path / "bad.glb", None)


def test_livelink_csv_rows_land_on_frames_of_their_timecodes(tmp_path):
    ds, seq = one_rig_sequence(tmp_path / "rig.zarr")
    export_dataset(ds, "livelink", tmp_path)
    names, frames, values = bi.read_livelink_csv(tmp_path / f"{seq.name}.csv", 60.0)
    assert names[:2] == ["EyeBlinkLeft", "EyeLookDownLeft"] and frames == list(range(seq.n_frames))
    column = names.index("JawOpen")
    assert np.allclose([row[column] for row in values], np.clip(seq.frames[:, 0], 0, 1), atol=1e-9)  # the export clamps to [0, 1]
    (tmp_path / "short.csv").write_text("Timecode,BlendshapeCount,A\n00:00:00:00.000,1\n")
    with pytest.raises(bi.ImportFailure, match="short.csv:2: 2 fields, the header has 3"):
        bi.read_livelink_csv(tmp_path / "short.csv", 60.0)


def test_the_script_says_where_it_is_and_refuses_plain_python(tmp_path):
    where = subprocess.run([sys.executable, "-m", "fdtools.contrib.blender_import", "--path"], capture_output=True, text=True, timeout=60)
    assert where.returncode == 0 and Path(where.stdout.strip()) == SCRIPT.resolve()
    plain = subprocess.run([sys.executable, str(SCRIPT), "take.glb"], capture_output=True, text=True, timeout=60)
    assert plain.returncode == 1 and plain.stderr.startswith("error: run this script with Blender")


# ---- Blender ------------------------------------------------------------------------------------

@slow
@needs_blender
def test_blender_imports_a_glb_at_24_fps_onto_a_chosen_mesh_with_keys_on_frames(tmp_path):
    store = tmp_path / "rig.zarr"
    ds, seq = one_rig_sequence(store, ("jawOpen", "eyeBlinkLeft", "browInnerUp"))  # 60 fps
    model = write_two_mesh_model(tmp_path / "avatar.glb", own_animations=("Idle",))
    export_dataset(ds, "glb", tmp_path / "out", options={"model": model, "fps": 24})
    glb = tmp_path / "out" / f"{seq.name}.glb"
    summary, scene = import_and_dump(str(glb), "--mesh", "Face", "--save", str(tmp_path / "take.blend"), blend=tmp_path / "take.blend")
    expected = resample_frames(seq.frames, resample_positions(seq.n_frames, ds.fps, 24.0))
    assert summary["fps"] == 24.0 and summary["bound"] == {"Jaw_Open": "jaw_open", "EyeBlink_L": "eyeBlink_L"}
    assert summary["unbound"] == ["Tongue_Curl", "jawOpen"]  # the teeth's jawOpen: the head's Jaw_Open has the key
    assert summary["audio"].endswith(f"{seq.name}.wav")
    assert (scene["fps"], scene["fps_base"]) == (24, 1.0) and scene["range"] == [0, len(expected) - 1]
    assert scene["objects"] == ["Face"]  # the imported avatar objects are removed
    assert [Path(s).name for s in scene["sounds"]] == [f"{seq.name}.wav"]
    face = scene["actions"]["Face"]
    assert face["name"] == seq.name and face["keys"]["jaw_open"] == list(range(len(expected)))  # one key on every frame
    assert np.allclose(face["curves"]["jaw_open"], expected[:, 0], atol=1e-6)
    assert np.allclose(face["curves"]["eyeBlink_L"], expected[:, 1], atol=1e-6)
    assert "cheekPuff" not in face["curves"]


@slow
@needs_blender
def test_blender_plays_our_clip_of_a_model_export_first_without_a_target_mesh(tmp_path):
    store = tmp_path / "rig.zarr"
    ds, seq = one_rig_sequence(store)
    model = write_two_mesh_model(tmp_path / "avatar.glb", own_animations=("Idle", "Blink"))
    export_dataset(ds, "glb", tmp_path / "out", options={"model": model})
    _, scene = import_and_dump(str(tmp_path / "out" / f"{seq.name}.glb"), "--no-audio",
                               scene="import bpy; bpy.ops.wm.read_factory_settings(use_empty=True)")
    assert (scene["fps"], scene["range"]) == (60, [0, seq.n_frames - 1]) and scene["sounds"] == []
    head = scene["actions"]["Head"]
    assert head["name"].startswith(seq.name)  # ours is the active action, not the model's Idle or Blink
    assert np.allclose(head["curves"]["Jaw_Open"], seq.frames[:, 0], atol=1e-6)


@slow
@needs_blender
def test_blender_imports_a_live_link_csv_onto_a_mesh_and_refuses_bad_input(tmp_path):
    store = tmp_path / "rig.zarr"
    ds, seq = one_rig_sequence(store)
    export_dataset(ds, "livelink", tmp_path / "csv")
    csv = tmp_path / "csv" / f"{seq.name}.csv"
    summary, scene = import_and_dump(str(csv), "--mesh", "Face")
    assert summary["bound"]["JawOpen"] == "jaw_open" and summary["bound"]["EyeBlinkLeft"] == "eyeBlink_L"
    assert summary["bound"]["CheekPuff"] == "cheekPuff" and "HeadYaw" in summary["unbound"]
    assert (scene["fps"], scene["range"]) == (60, [0, seq.n_frames - 1])
    assert np.allclose(scene["actions"]["Face"]["curves"]["jaw_open"], np.clip(seq.frames[:, 0], 0, 1), atol=1e-9)  # as clamped in the CSV
    assert not np.any(scene["actions"]["Face"]["curves"]["cheekPuff"])  # written as 0 in the CSV
    missing = blender("--python-expr", FACE, "--python", str(SCRIPT), "--", str(csv), "--mesh", "Nose")
    assert missing.returncode == 1 and "error: --mesh Nose: --mesh must name a mesh object with shape keys" in missing.stderr
