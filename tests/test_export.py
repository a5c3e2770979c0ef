"""``fdtools export``: every format re-read by an independent reader (pygltflib, usd-core, the fdtools
ingest readers, numpy), with fps and audio checked."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from typer.testing import CliRunner

from fdtools import open_store
from fdtools.cli import app
from fdtools.errors import ConfigError, FormatError
from fdtools.export import EXPORTERS, export_dataset
from fdtools.export.livelink import HEADER, format_timecode
from fdtools.formats.livelink import parse_timecode
from fdtools.rigs.arkit import ARKIT_51
from fdtools.rigs.ray import parse_ray_controls, synthetic_ray_rig
from tests.store_factory import rig_description, vertex_description, write_toy


@pytest.fixture(scope="module")
def rig_store(tmp_path_factory) -> Path:
    store = tmp_path_factory.mktemp("rig") / "s.zarr"
    write_toy(store, "toy", rig_description(), n=2)
    return store


@pytest.fixture(scope="module")
def vertex_store(tmp_path_factory) -> Path:
    store = tmp_path_factory.mktemp("vertex") / "v.zarr"
    write_toy(store, "mesh", vertex_description(n_vertices=12), n=2)
    return store


def first(store: Path):
    ds = next(iter(open_store(store)))
    return ds, ds.sequence(ds.sequences[0])


def gltf_arrays(path: Path):
    import pygltflib

    doc = pygltflib.GLTF2().load(str(path))
    blob = doc.binary_blob() if path.suffix == ".glb" else (path.parent / doc.buffers[0].uri).read_bytes()

    def read(index: int) -> np.ndarray:
        accessor = doc.accessors[index]
        view = doc.bufferViews[accessor.bufferView]
        dtype = np.float32 if accessor.componentType == 5126 else np.uint32
        return np.frombuffer(blob[view.byteOffset:view.byteOffset + view.byteLength], dtype)

    return doc, read


def check_audio(wav: Path, seq) -> None:
    data, rate = sf.read(str(wav), dtype="float32")
    assert rate == 16_000 and len(data) in (seq.n_samples, seq.n_samples + 1)  # + 1: padded to cover the last frame
    assert len(data) >= seq.n_frames * 16_000 / seq.fps - 1e-6
    assert np.abs(data[:seq.n_samples] - seq.audio).max() < 2 / 32768  # 16-bit quantisation


@pytest.mark.parametrize("fmt", ["gltf", "glb"])
def test_gltf_rig_animation_has_frames_times_targets_weights(rig_store, tmp_path, fmt):
    ds, seq = first(rig_store)
    export_dataset(ds, fmt, tmp_path)
    doc, read = gltf_arrays(tmp_path / f"{seq.name}.{fmt}")
    sampler = doc.animations[0].samplers[0]
    names = doc.meshes[0].extras["targetNames"]
    assert names == ds.channel_names and len(doc.meshes[0].primitives[0].targets) == len(names)
    assert doc.accessors[sampler.input].count == seq.n_frames
    assert doc.accessors[sampler.output].count == seq.n_frames * len(names)  # frames x targets
    assert np.allclose(read(sampler.input), np.arange(seq.n_frames) / ds.fps)
    assert np.array_equal(read(sampler.output).reshape(seq.n_frames, -1), seq.frames)
    assert doc.animations[0].channels[0].target.path == "weights" and doc.animations[0].extras["fps"] == ds.fps
    check_audio(tmp_path / f"{seq.name}.wav", seq)


def test_gltf_vertex_animation_is_a_motion_basis_within_its_tolerance(vertex_store, tmp_path):
    ds, seq = first(vertex_store)
    export_dataset(ds, "glb", tmp_path, sequences=[seq.name], options={"vertex_tolerance": 1e-5})
    doc, read = gltf_arrays(tmp_path / f"{seq.name}.glb")
    prim = doc.meshes[0].primitives[0]
    assert np.array_equal(read(prim.attributes.POSITION).reshape(-1, 3), seq.template)
    assert np.array_equal(read(prim.indices).reshape(-1, 3), ds.faces)
    normals = read(prim.attributes.NORMAL).reshape(-1, 3)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1, atol=1e-5)
    sampler = doc.animations[0].samplers[0]
    n_targets = len(prim.targets)
    assert sampler.interpolation == "LINEAR" and 0 < n_targets <= min(seq.n_frames, 3 * len(seq.template))
    assert np.allclose(read(sampler.input), np.arange(seq.n_frames) / ds.fps)
    weights = read(sampler.output).reshape(seq.n_frames, n_targets)
    targets = np.stack([read(t["POSITION"]).reshape(-1, 3) for t in prim.targets])
    assert all(t["NORMAL"] is not None for t in prim.targets)
    rebuilt = seq.template + np.einsum("tk,kvd->tvd", weights, targets)
    diagonal = np.linalg.norm(np.ptp(seq.template, axis=0))
    error = np.linalg.norm(rebuilt - seq.vertices, axis=2).max()
    record = doc.animations[0].extras
    assert error <= 1e-5 * diagonal * 1.01 and record["max_error"] <= record["tolerance"] == pytest.approx(1e-5 * diagonal)
    assert record["morph_targets"] == n_targets and doc.meshes[0].extras["targetNames"][0] == "motion_000"


def test_gltf_vertex_basis_is_small_for_a_low_rank_clip_and_refused_past_its_target_limit(tmp_path):
    from fdtools.export.motion_basis import motion_basis

    rng = np.random.default_rng(3)
    template = rng.normal(size=(300, 3)).astype(np.float32)
    modes = rng.normal(size=(4, 300, 3)).astype(np.float32) * 0.05
    t = np.arange(1500) / 30.0
    clip = template + np.einsum("tk,kvd->tvd", np.stack([np.sin(t * (k + 1)) for k in range(4)], 1), modes).astype(np.float32)
    basis = motion_basis(clip, template, None)
    assert basis.targets.shape == (4, 300, 3) and basis.weights.shape == (1500, 4) and basis.max_error <= basis.tolerance
    noisy = clip + rng.normal(scale=0.01, size=clip.shape).astype(np.float32)  # full rank: no small basis exists
    with pytest.raises(ConfigError, match=r"clip.glb: 1500 frames need more than 16 morph targets .* raise --vertex-tolerance"):
        motion_basis(noisy, template, None, max_targets=16, where="clip.glb")
    with pytest.raises(ConfigError, match=r"--max-morph-targets must be in \[1, 2048\]"):
        motion_basis(clip, template, None, max_targets=4096)
    with pytest.raises(ConfigError, match="--vertex-tolerance must be in"):
        motion_basis(clip, template, None, tolerance=0)


def test_usd_rig_reopens_with_one_time_sample_per_frame(rig_store, tmp_path):
    from pxr import Usd, UsdSkel

    ds, seq = first(rig_store)
    export_dataset(ds, "usd", tmp_path)
    stage = Usd.Stage.Open(str(tmp_path / f"{seq.name}.usda"))
    assert stage.GetTimeCodesPerSecond() == ds.fps and stage.GetFramesPerSecond() == ds.fps
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, seq.n_frames - 1)
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Root/Skeleton/Animation"))
    assert list(anim.GetBlendShapesAttr().Get()) == ds.channel_names
    weights = anim.GetBlendShapeWeightsAttr()
    assert weights.GetTimeSamples() == [float(k) for k in range(seq.n_frames)]
    for k in (0, seq.n_frames // 2, seq.n_frames - 1):
        assert np.array_equal(np.array(weights.Get(k), np.float32), seq.frames[k])
    skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath("/Root/Skeleton"))
    query = UsdSkel.Cache().GetSkelQuery(skeleton).GetAnimQuery()
    assert query.GetPrim().GetPath() == anim.GetPath()  # the skeleton is bound to the animation
    assert np.allclose(np.array(query.ComputeBlendShapeWeights(3)), seq.frames[3])
    audio = stage.GetPrimAtPath("/Root/Audio")
    assert audio.GetAttribute("filePath").Get().path == f"./{seq.name}.wav"
    assert stage.GetRootLayer().customLayerData["fdtools"]["fps"] == ds.fps


def test_usd_vertex_points_are_time_sampled(vertex_store, tmp_path):
    from pxr import Usd, UsdGeom

    ds, seq = first(vertex_store)
    export_dataset(ds, "usd", tmp_path, sequences=[seq.name])
    stage = Usd.Stage.Open(str(tmp_path / f"{seq.name}.usdc"))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Root/Face"))
    assert len(mesh.GetPointsAttr().GetTimeSamples()) == seq.n_frames
    assert np.array_equal(np.array(mesh.GetPointsAttr().Get(2)), seq.vertices[2])
    assert np.array_equal(np.array(mesh.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3), ds.faces)


def parse_anim(path: Path) -> tuple[dict[str, str], dict[tuple[str, str], list[tuple[int, float]]]]:
    header, curves, current = {}, {}, None
    for line in path.read_text().splitlines():
        words = line.strip().rstrip(";").split()
        if not words:
            continue
        if words[0] in ("timeUnit", "startTime", "endTime", "animVersion"):
            header[words[0]] = words[1]
        elif words[0] == "anim":
            current = (words[3], words[1])
            curves[current] = []
        elif re.fullmatch(r"\d+", words[0]) and len(words) == 7:
            curves[current].append((int(words[0]), float(words[1])))
    return header, curves


def test_maya_anim_keys_every_frame_of_every_channel(rig_store, tmp_path):
    ds, seq = first(rig_store)
    export_dataset(ds, "maya", tmp_path)
    header, curves = parse_anim(tmp_path / f"{seq.name}.anim")
    assert header["timeUnit"] == "ntscf" and header["endTime"] == str(seq.n_frames)  # 60 fps
    assert list(curves) == [("blendShape1", n) for n in ds.channel_names]
    for column, keys in enumerate(curves.values()):
        assert [k for k, _ in keys] == list(range(1, seq.n_frames + 1))
        assert np.allclose([v for _, v in keys], seq.frames[:, column], rtol=1e-8, atol=0)


def test_maya_ray_rig_exports_anim_attributes_and_the_control_csv(tmp_path):
    from fdtools.formats.maya import read_rig_csv

    rig = synthetic_ray_rig()
    names = rig.channel_names[:10]
    write_toy(tmp_path / "s.zarr", "ray", rig_description(names=tuple(names)), n=1)
    ds, seq = first(tmp_path / "s.zarr")
    export_dataset(ds, "maya", tmp_path / "anim")
    _, curves = parse_anim(tmp_path / "anim" / f"{seq.name}.anim")
    control, attribute = names[0].rsplit(".", 1)
    assert next(iter(curves)) == (control, _compound(attribute))
    export_dataset(ds, "maya-csv", tmp_path / "csv")
    data, header, _ = read_rig_csv(tmp_path / "csv" / f"{seq.name}.csv", names)
    assert header is None and np.array_equal(data, seq.frames)  # %.9g round-trips float32 exactly
    assert (tmp_path / "csv" / f"{seq.name}.csv").read_text().endswith("\n#EOF")
    lists = parse_ray_controls(tmp_path / "csv" / "RayControls.txt", tmp_path / "csv" / "RayControls2.txt")
    assert lists.channel_names == names


def _compound(attribute: str) -> str:
    for prefix in ("translate", "rotate", "scale"):
        if attribute.startswith(prefix):
            return f"{prefix}.{attribute}"
    return attribute


@pytest.mark.parametrize("fmt", ["obj", "ply"])
def test_mesh_sequences_reingest_exactly_as_meshseq(vertex_store, tmp_path, fmt):
    from fdtools.ingest import ingest

    ds, _ = first(vertex_store)
    export_dataset(ds, fmt, tmp_path / "out")
    assert sorted(p.name for p in (tmp_path / "out" / "templates").iterdir()) == [f"{s}.{fmt}" for s in sorted(ds.subjects)]
    ingest("meshseq", tmp_path / "out", tmp_path / "again.zarr", name="mesh", options={"fps": ds.fps, "subject_pattern": r"^(.+)_[^_]+$"})
    again = open_store(tmp_path / "again.zarr")["mesh"]
    assert again.sequences == ds.sequences
    for name in ds.sequences:
        a, b = ds.sequence(name), again.sequence(name)
        assert np.array_equal(a.frames, b.frames) and b.fps == a.fps and np.array_equal(a.template, b.template)
        assert abs(b.n_samples - a.n_samples) <= 1 and b.n_frames == a.n_frames


def test_npy_holds_the_frames_and_a_sidecar(vertex_store, rig_store, tmp_path):
    for store in (vertex_store, rig_store):
        ds, seq = first(store)
        report = export_dataset(ds, "npy", tmp_path / ds.name, sequences=[seq.name])
        data = np.load(tmp_path / ds.name / f"{seq.name}.npy", allow_pickle=False)
        meta = json.loads((tmp_path / ds.name / f"{seq.name}.json").read_text())
        expected = seq.vertices if ds.kind == "vertex" else seq.frames
        assert np.array_equal(data, expected) and meta["fps"] == ds.fps and meta["shape"] == list(expected.shape)
        manifest = json.loads((tmp_path / ds.name / "fdtools-export.json").read_text())
        assert manifest["exports"]["npy"]["sequences"][0]["files"] == report["sequences"][0]["files"]


def test_livelink_export_of_51_channels_fills_the_rest_with_zero(tmp_path):
    from fdtools.ingest import ingest

    from dataclasses import replace

    from fdtools.store import DatasetWriter
    from tests.store_factory import toy_sequences

    desc = rig_description(names=ARKIT_51)
    with DatasetWriter(tmp_path / "s.zarr", "beat", desc, provenance={"command": "test"}) as writer:
        for toy in toy_sequences(desc, 1):  # blendshape weights live in [0, 1]; ingest checks the range
            writer.add(replace(toy, frames=(1 / (1 + np.exp(-toy.frames))).astype(np.float32)))
    ds, seq = first(tmp_path / "s.zarr")
    report = export_dataset(ds, "livelink", tmp_path / "out")
    assert "TongueOut" in report["notes"][0] and "HeadYaw" in report["notes"][0]
    lines = (tmp_path / "out" / f"{seq.name}.csv").read_text().splitlines()
    assert lines[0].split(",") == list(HEADER) and len(HEADER) == 63 and len(lines) == seq.n_frames + 1
    first_row = lines[1].split(",")
    assert first_row[0] == "00:00:00:00.000" and first_row[1] == "61" and re.fullmatch(r"-?\d\.\d{10}", first_row[2])
    assert lines[2].split(",")[0] == "00:00:00:01.000"  # 60 fps on the 60-frame timecode base
    ingest("livelink", tmp_path / "out", tmp_path / "again.zarr", name="llf")
    again = open_store(tmp_path / "again.zarr")["llf"].sequence(seq.name)
    assert again.fps == ds.fps and again.n_frames == seq.n_frames
    columns = open_store(tmp_path / "again.zarr")["llf"].channel_names
    got = again.frames[:, [columns.index(n) for n in ds.channel_names]]
    assert np.allclose(got, seq.frames, atol=5e-11 + 1e-7)
    assert not again.frames[:, columns.index("tongueOut")].any()


# The header line of a real Live Link Face capture (shared data livelinkface/S07-001.csv), written out
# here so that a reordered fdtools header cannot agree with itself
LIVE_LINK_FACE_HEADER = (
    "Timecode,BlendShapeCount,EyeBlinkLeft,EyeLookDownLeft,EyeLookInLeft,EyeLookOutLeft,EyeLookUpLeft,EyeSquintLeft,EyeWideLeft,"
    "EyeBlinkRight,EyeLookDownRight,EyeLookInRight,EyeLookOutRight,EyeLookUpRight,EyeSquintRight,EyeWideRight,JawForward,JawRight,"
    "JawLeft,JawOpen,MouthClose,MouthFunnel,MouthPucker,MouthRight,MouthLeft,MouthSmileLeft,MouthSmileRight,MouthFrownLeft,"
    "MouthFrownRight,MouthDimpleLeft,MouthDimpleRight,MouthStretchLeft,MouthStretchRight,MouthRollLower,MouthRollUpper,"
    "MouthShrugLower,MouthShrugUpper,MouthPressLeft,MouthPressRight,MouthLowerDownLeft,MouthLowerDownRight,MouthUpperUpLeft,"
    "MouthUpperUpRight,BrowDownLeft,BrowDownRight,BrowInnerUp,BrowOuterUpLeft,BrowOuterUpRight,CheekPuff,CheekSquintLeft,"
    "CheekSquintRight,NoseSneerLeft,NoseSneerRight,TongueOut,HeadYaw,HeadPitch,HeadRoll,LeftEyeYaw,LeftEyePitch,LeftEyeRoll,"
    "RightEyeYaw,RightEyePitch,RightEyeRoll"
)


def test_livelink_header_is_the_apps_and_each_column_holds_its_own_channel(tmp_path):
    from fdtools.store import DatasetWriter
    from fdtools.formats.base import SourceSequence

    desc = rig_description(names=ARKIT_51)
    n = 5
    # channel j holds (j + 1) / 100 plus a small per-frame ramp: every column is identifiable by its value
    frames = ((np.arange(len(ARKIT_51))[None, :] + 1) / 100 + np.arange(n)[:, None] * 1e-4).astype(np.float32)
    with DatasetWriter(tmp_path / "s.zarr", "beat", desc, provenance={"command": "test"}) as writer:
        writer.add(SourceSequence(name="take", subject="s", frames=frames, fps=desc.fps, source_file="", source_sha256=""))
    ds, seq = first(tmp_path / "s.zarr")
    export_dataset(ds, "livelink", tmp_path / "out")
    lines = (tmp_path / "out" / "take.csv").read_text().splitlines()
    assert lines[0] == LIVE_LINK_FACE_HEADER
    header = LIVE_LINK_FACE_HEADER.split(",")
    rows = np.array([[float(v) for v in line.split(",")[2:]] for line in lines[1:]])
    for j, name in enumerate(ARKIT_51):
        column = header.index(name[0].upper() + name[1:]) - 2
        np.testing.assert_allclose(rows[:, column], frames[:, j], atol=1e-9, err_msg=name)
    assert not rows[:, [header.index(c) - 2 for c in header[header.index("TongueOut"):]]].any()  # absent channels are 0


def test_the_written_header_is_the_real_capture_header(shared_data):
    assert (shared_data / "livelinkface" / "S07-001.csv").read_text().splitlines()[0] == LIVE_LINK_FACE_HEADER == ",".join(HEADER)


def test_timecodes_carry_and_parse_back():
    assert format_timecode(3600 * 12 + 27 * 60 + 47 + 47.169 / 60, 60) == "12:27:47:47.169"
    assert format_timecode(59.9999999, 60) == "00:01:00:00.000"  # no "59:60.000"
    for t in (0.0, 1 / 30, 12.345, 86_399.5):
        assert abs(parse_timecode(format_timecode(t, 60), 60) - t) < 1e-3 / 60 + 1e-9


def test_export_refuses_what_a_format_cannot_hold(rig_store, vertex_store, tmp_path):
    ds, _ = first(vertex_store)
    with pytest.raises(ConfigError, match="format 'livelink' exports rig data; this dataset is vertex"):
        export_dataset(ds, "livelink", tmp_path)
    write_toy(tmp_path / "s.zarr", "custom", rig_description(names=("Mouth_Open", "Blink_L", "Brows", "Lids")), n=1)
    ds, _ = first(tmp_path / "s.zarr")
    with pytest.raises(ConfigError, match="retarget to ARKit first"):
        export_dataset(ds, "livelink", tmp_path / "x")
    assert not (tmp_path / "x").exists()
    ds, _ = first(rig_store)
    with pytest.raises(ConfigError, match="no sequence"):
        export_dataset(ds, "npy", tmp_path, sequences=["nope"])
    with pytest.raises(ConfigError, match="unknown export format"):
        export_dataset(ds, "fbx", tmp_path)
    assert set(EXPORTERS) == {"livelink", "gltf", "glb", "usd", "maya", "maya-csv", "obj", "ply", "npy"}


def test_export_cli_json_and_one_line_errors(rig_store, tmp_path):
    ds, seq = first(rig_store)
    result = CliRunner().invoke(app, ["export", str(rig_store), "--format", "glb", "--out", str(tmp_path), "--sequence", seq.name, "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert [e["sequence"] for e in report["sequences"]] == [seq.name] and report["sequences"][0]["fps"] == ds.fps
    import subprocess
    import sys

    bad = subprocess.run([sys.executable, "-c", "from fdtools.cli import main; main()", "export", str(rig_store), "--format", "obj", "--out", str(tmp_path)],
                         capture_output=True, text=True)
    assert bad.returncode == 1 and bad.stderr.strip().count("\n") == 0 and "vertex" in bad.stderr


def test_demo_step_retargets_to_the_shipped_rig_and_exports_every_format(tmp_path):
    from fdtools.demo.export import RIG_FORMATS, VERTEX_FORMATS, retarget_and_export

    write_toy(tmp_path / "s.zarr", "beat", rig_description(names=ARKIT_51), n=2)
    write_toy(tmp_path / "s.zarr", "mesh", vertex_description(n_vertices=12), n=1)
    messages: list[str] = []
    summary = retarget_and_export(tmp_path / "s.zarr", "beat", tmp_path / "export", messages.append, vertex_dataset="mesh", sequences=1)
    assert summary["matches"] == {"canonical": 17}  # the rig's own convention, every name recognised
    custom = open_store(summary["retargeted_store"])["beat"]
    assert custom.channel_names[:2] == ["Jaw_Open", "Mouth_Close"]
    exported = {key.split(":")[1] for key in summary["exports"]}
    assert exported == set(RIG_FORMATS) | {"livelink"} | set(VERTEX_FORMATS)
    assert all(summary["exports"][key]["files"] for key in summary["exports"])
    assert any(m.startswith("retarget init") for m in messages)


def write_two_mesh_model(path: Path, own_animations: tuple[str, ...] = ()) -> Path:
    """A GLB rig: a head mesh with three named morph targets and a teeth mesh with one; optionally
    animations of its own (each a 2-key weights animation of the head, as a rig's idle/blink takes)."""
    import pygltflib as g

    base = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    times, weights = np.array([0, 1], np.float32), np.array([0, 1, 0, 1, 0, 1], np.float32)
    blob = base.tobytes() + np.full_like(base, 0.1).tobytes() + times.tobytes() + weights.tobytes()
    accessors = [g.Accessor(bufferView=0, componentType=5126, count=3, type="VEC3", min=[0, 0, 0], max=[1, 1, 0]),
                 g.Accessor(bufferView=1, componentType=5126, count=3, type="VEC3", min=[0.1] * 3, max=[0.1] * 3),
                 g.Accessor(bufferView=2, componentType=5126, count=2, type="SCALAR", min=[0], max=[1]),
                 g.Accessor(bufferView=3, componentType=5126, count=6, type="SCALAR")]
    def mesh(names):
        return g.Mesh(primitives=[g.Primitive(attributes=g.Attributes(POSITION=0), targets=[g.Attributes(POSITION=1)] * len(names))],
                      weights=[0.0] * len(names), extras={"targetNames": names})
    animations = [g.Animation(name=name, samplers=[g.AnimationSampler(input=2, output=3)],
                              channels=[g.AnimationChannel(sampler=0, target=g.AnimationChannelTarget(node=0, path="weights"))])
                  for name in own_animations]
    doc = g.GLTF2(scene=0, scenes=[g.Scene(nodes=[0, 1])], nodes=[g.Node(mesh=0, name="Head"), g.Node(mesh=1, name="Teeth")],
                  meshes=[mesh(["Jaw_Open", "EyeBlink_L", "Tongue_Curl"]), mesh(["jawOpen"])], accessors=accessors,
                  bufferViews=[g.BufferView(buffer=0, byteOffset=0, byteLength=36), g.BufferView(buffer=0, byteOffset=36, byteLength=36),
                               g.BufferView(buffer=0, byteOffset=72, byteLength=8), g.BufferView(buffer=0, byteOffset=80, byteLength=24)],
                  buffers=[g.Buffer(byteLength=len(blob))], animations=animations)
    doc.set_binary_blob(blob)
    doc.save_binary(str(path))
    return path


def test_glb_export_onto_a_users_model_drives_its_targets_by_name(rig_store, tmp_path):
    ds, seq = first(rig_store)  # channels jawOpen, mouthClose, eyeBlinkLeft, browInnerUp
    model = write_two_mesh_model(tmp_path / "avatar.glb")
    report = export_dataset(ds, "glb", tmp_path / "out", sequences=[seq.name], options={"model": model})
    assert report["notes"][0] == "avatar.glb Head: 2/3 morph targets driven; held at 0: Tongue_Curl"
    assert report["notes"][2] == "channels no morph target of avatar.glb takes: mouthClose, browInnerUp"
    doc, read = gltf_arrays(tmp_path / "out" / f"{seq.name}.glb")
    assert [n.name for n in doc.nodes] == ["Head", "Teeth"] and len(doc.meshes) == 2  # the model itself is kept
    animation = doc.animations[0]
    assert [c.target.node for c in animation.channels] == [0, 1] and animation.extras["fps"] == ds.fps
    head = read(animation.samplers[0].output).reshape(seq.n_frames, 3)
    teeth = read(animation.samplers[1].output).reshape(seq.n_frames, 1)
    frames = seq.frames
    assert np.array_equal(head[:, 0], frames[:, 0]) and np.array_equal(head[:, 1], frames[:, 2]) and not head[:, 2].any()
    assert np.array_equal(teeth[:, 0], frames[:, 0])
    assert np.array_equal(read(0)[:9].reshape(3, 3), np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32))
    (tmp_path / "plain.glb").write_bytes((tmp_path / "out" / f"{seq.name}.glb").read_bytes()[:20])
    with pytest.raises(FormatError, match="plain.glb"):
        export_dataset(ds, "glb", tmp_path / "bad", options={"model": tmp_path / "plain.glb"})


def test_glb_onto_a_model_with_its_own_animations_puts_ours_first_or_replaces_them(rig_store, tmp_path):
    ds, seq = first(rig_store)
    model = write_two_mesh_model(tmp_path / "avatar.glb", own_animations=("Idle", "Blink"))
    report = export_dataset(ds, "glb", tmp_path / "kept", sequences=[seq.name], options={"model": model})
    doc, _ = gltf_arrays(tmp_path / "kept" / f"{seq.name}.glb")
    assert [a.name for a in doc.animations] == [seq.name, "Idle", "Blink"]
    assert doc.animations[1].samplers[0].output == 3  # the model's own takes still read their own keys
    assert doc.asset.extras["fps"] == ds.fps and doc.asset.extras["sequence"] == seq.name
    assert "avatar.glb: its own animations kept after ours (ours is the first): Idle, Blink" in report["notes"]
    manifest = json.loads((tmp_path / "kept" / "fdtools-export.json").read_text())
    entry = manifest["exports"]["glb"]["sequences"][0]
    assert entry["animation"] == {"name": seq.name, "index": 0, "model_animations": ["Idle", "Blink"]}

    report = export_dataset(ds, "glb", tmp_path / "replaced", sequences=[seq.name], options={"model": model, "replace_animations": True})
    doc, _ = gltf_arrays(tmp_path / "replaced" / f"{seq.name}.glb")
    assert [a.name for a in doc.animations] == [seq.name]
    assert "avatar.glb: its own animations dropped (--replace-animations): Idle, Blink" in report["notes"]
    entry = json.loads((tmp_path / "replaced" / "fdtools-export.json").read_text())["exports"]["glb"]["sequences"][0]
    assert entry["animation"] == {"name": seq.name, "index": 0, "dropped_model_animations": ["Idle", "Blink"]}
    with pytest.raises(ConfigError, match="--replace-animations drops the animations of a --model"):
        export_dataset(ds, "glb", tmp_path / "bad", options={"replace_animations": True})


@pytest.mark.parametrize("fmt", ["glb", "npy"])
def test_export_fps_resamples_so_keys_land_on_the_target_rate(rig_store, tmp_path, fmt):
    ds, seq = first(rig_store)  # 60 fps, to a 24 fps scene
    report = export_dataset(ds, fmt, tmp_path, sequences=[seq.name], options={"fps": 24})
    expected_count = round(seq.n_frames * 24 / ds.fps)
    entry = report["sequences"][0]
    assert (entry["fps"], entry["frames"], entry["source_fps"], entry["source_frames"]) == (24.0, expected_count, 60.0, seq.n_frames)
    assert "resampled from 60 to 24 fps" in report["notes"][-1]
    if fmt == "glb":
        doc, read = gltf_arrays(tmp_path / f"{seq.name}.glb")
        assert doc.asset.extras["fps"] == 24.0 and doc.animations[0].extras["fps"] == 24.0
        times = read(doc.animations[0].samplers[0].input)
        assert np.allclose(times * 24, np.arange(expected_count), atol=1e-4)  # one key on every 24 fps frame
        values = read(doc.animations[0].samplers[0].output).reshape(expected_count, -1)
    else:
        values = np.load(tmp_path / f"{seq.name}.npy")
        assert json.loads((tmp_path / f"{seq.name}.json").read_text())["fps"] == 24.0
    stored = seq.frames
    source_time = np.minimum(np.arange(expected_count) / 24.0, (seq.n_frames - 1) / ds.fps)
    for c in range(stored.shape[1]):  # independent check: numpy's linear interpolation of the stored curve
        assert np.allclose(values[:, c], np.interp(source_time, np.arange(seq.n_frames) / ds.fps, stored[:, c]), atol=1e-6)
    assert np.array_equal(values[::2], stored[::5][:len(values[::2])])  # every 5th stored frame is a 24 fps frame, exactly
    with pytest.raises(ConfigError, match=r"--fps must be in \(0, 1000\]"):
        export_dataset(ds, fmt, tmp_path / "bad", options={"fps": 0})
