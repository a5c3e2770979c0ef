"""Retargeting: name sets, canonical keys and fuzzy matching, the map format and its check, init, apply,
and the real Live Link Face capture round trip (ingest -> retarget -> export -> ingest)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from fdtools import open_store
from fdtools.cli import app
from fdtools.errors import ConfigError, FormatError
from fdtools.retarget import NAME_SETS, bundled_maps, canonical_key, check_map_document, get_name_set, load_map, match_names
from fdtools.retarget.apply import apply_map
from fdtools.retarget.init import init_map, source_channels
from fdtools.retarget.mapfile import RetargetMapError, save_map
from fdtools.retarget.rigfiles import read_rig_channels
from fdtools.rigs.arkit import ARKIT_51, ARKIT_52, F51_ORDER, HEAD_EYE_ROTATIONS, LLF_VALUE_COLUMNS
from fdtools.rigs.ray import synthetic_ray_rig, write_ray_controls
from tests.store_factory import rig_description, vertex_description, write_toy


def pascal(name: str) -> str:
    return name[0].upper() + name[1:]


def upper_snake(name: str) -> str:
    out = "".join(f"_{c}" if c.isupper() else c for c in name)
    return out.upper()


def side_suffix(name: str) -> str:
    for side, short in (("Left", "_L"), ("Right", "_R")):
        if name.endswith(side):
            return name[: -len(side)] + short
    return name


FAMILIES = {"camelCase": lambda n: n, "PascalCase": pascal, "UPPER_SNAKE": upper_snake, "_L/_R": side_suffix}


# ---- name sets -----------------------------------------------------------------------------------

def test_name_sets_have_their_published_sizes_and_orders():
    sizes = {name: len(s) for name, s in NAME_SETS.items()}
    assert sizes == {"arkit52": 52, "arkit61": 61, "livelink": 61, "beat51": 51, "mediapipe": 52, "vrm1": 18}
    assert get_name_set("ARKit-52").names[:2] == ("eyeBlinkLeft", "eyeLookDownLeft")
    llf = get_name_set("livelink").names
    assert llf.index("JawRight") + 1 == llf.index("JawLeft") and llf.index("MouthRight") + 1 == llf.index("MouthLeft")
    assert llf[52:] == tuple(pascal(n) for n in HEAD_EYE_ROTATIONS)
    assert "tongueOut" not in get_name_set("beat51").names and list(get_name_set("beat51").names) == sorted(ARKIT_51)
    assert get_name_set("mediapipe").names[0] == "_neutral" and get_name_set("mediapipe").names[1:] == F51_ORDER
    with pytest.raises(ConfigError, match="unknown name set"):
        get_name_set("faceit")


@pytest.mark.parametrize("family", FAMILIES)
def test_every_spelling_family_has_the_canonical_key_of_the_arkit_name(family):
    spell = FAMILIES[family]
    for name in ARKIT_52:
        assert canonical_key(spell(name)) == canonical_key(name), (family, name, spell(name))


# Typos, dropped letters and abbreviations, in each of the four spelling families.
FUZZY_VARIANTS = {
    "camelCase": {"eyeBlnkLeft": "eyeBlinkLeft", "mouthSmilRight": "mouthSmileRight", "jawOpn": "jawOpen", "cheekPuf": "cheekPuff"},
    "PascalCase": {"EyeBlnkLeft": "eyeBlinkLeft", "MouthFrwnRight": "mouthFrownRight", "BrowInerUp": "browInnerUp", "NoseSner": None},
    "UPPER_SNAKE": {"EYE_BLNK_LEFT": "eyeBlinkLeft", "MOUTH_PUCKR": "mouthPucker", "JAW_FORWRD": "jawForward", "BROW_DOWN_RIGT": "browDownRight"},
    "_L/_R": {"eyeBlnk_L": "eyeBlinkLeft", "browDwn_R": "browDownRight", "mouthSmil_L": "mouthSmileLeft", "noseSner_R": "noseSneerRight"},
}


@pytest.mark.parametrize("family", FUZZY_VARIANTS)
def test_fuzzy_matching_recovers_misspelt_names_of_each_family(family):
    variants = {k: v for k, v in FUZZY_VARIANTS[family].items() if v is not None}
    matches = {m.target: m for m in match_names(ARKIT_52, list(variants))}
    for variant, expected in variants.items():
        assert matches[variant].source == expected, (variant, matches[variant])
        assert matches[variant].method == "fuzzy" and 0.75 <= matches[variant].score < 1.0


def test_matching_prefers_exact_then_canonical_and_never_crosses_sides():
    targets = ["jawOpen", "EyeBlinkLeft", "EYE_BLINK_RIGHT", "eyeSquint_L", "blinkyThing", "eyeWideRite"]
    matches = {m.target: m for m in match_names(ARKIT_52, targets)}
    assert (matches["jawOpen"].method, matches["jawOpen"].source) == ("exact", "jawOpen")
    assert (matches["EyeBlinkLeft"].method, matches["EyeBlinkLeft"].source) == ("canonical", "eyeBlinkLeft")
    assert matches["EYE_BLINK_RIGHT"].source == "eyeBlinkRight" and matches["eyeSquint_L"].source == "eyeSquintLeft"
    assert matches["blinkyThing"].method == "none" and matches["blinkyThing"].source is None
    # "Rite" is not a side word: the shape has no side, so it must not pick eyeWideLeft or eyeWideRight
    assert matches["eyeWideRite"].source is None
    left_only = match_names(["browDownRight"], ["browDown_L"])
    assert left_only[0].source is None


# ---- the map file and its check ------------------------------------------------------------------

def test_bundled_maps_are_valid_and_cover_the_requested_pairs():
    maps = {name: load_map(name) for name in bundled_maps()}
    assert set(maps) == {"arkit52-to-vrm1", "beat51-to-arkit52", "arkit52-to-livelink", "livelink-to-arkit52", "facegood116-to-arkit52"}
    assert maps["arkit52-to-vrm1"].target_channels == list(NAME_SETS["vrm1"].names)
    assert maps["beat51-to-arkit52"].mapping_for("tongueOut").sources == []
    there, back = maps["arkit52-to-livelink"], maps["livelink-to-arkit52"]
    x = np.random.default_rng(0).uniform(0, 1, (7, 61)).astype(np.float32)
    x[:, 52:] -= 0.5  # rotations are signed and must not be clamped
    out = there.compile(list(there.source_channels)).apply(x)
    assert out.shape == (7, 61)
    assert np.array_equal(out[:, LLF_VALUE_COLUMNS.index("JawRight")], x[:, ARKIT_52.index("jawRight")])
    assert np.array_equal(back.compile(list(back.source_channels)).apply(out), x)


def test_evaluation_applies_weights_gain_offset_curve_then_clamp(tmp_path):
    doc = {
        "format": "fdtools-retarget-map", "version": 1, "name": "t",
        "source": {"channels": ["a", "b"]}, "target": {"channels": ["sum", "curved", "const"]},
        "mappings": [
            {"target": "sum", "sources": ["a", {"channel": "b", "weight": -2.0}], "gain": 0.5, "offset": 0.25, "clamp": [-1, 1]},
            {"target": "curved", "sources": ["a"], "curve": [[0, 0], [0.5, 0.1], [1, 1]], "clamp": None},
            {"target": "const", "sources": [], "offset": 0.3},
        ],
    }
    rmap, problems = check_map_document(doc)
    assert problems == [] and rmap is not None
    assert rmap.warnings == ["target 'const' has no source: constant 0.3"]
    x = np.array([[0.0, 0.0], [1.0, 0.25], [0.75, 2.0], [2.0, 0.0]], np.float32)
    y = rmap.compile(["b", "a"]).apply(x[:, ::-1])  # bound by name, not position
    expected_sum = np.clip(0.25 + 0.5 * (x[:, 0] - 2 * x[:, 1]), -1, 1)
    assert np.allclose(y[:, 0], expected_sum)
    assert np.allclose(y[:, 1], [0.0, 1.0, 0.55, 1.0])  # piecewise linear, constant beyond the last point
    assert np.allclose(y[:, 2], 0.3)


def broken_map() -> dict:
    return {
        "format": "fdtools-retarget-map", "version": 1, "name": "broken", "colour": "red",
        "source": {"name_set": "arkit52"},
        "target": {"channels": ["aa", "blink", "blink", "smile", "ou"]},
        "mappings": [
            {"target": "aa", "sources": ["jawOpn"]},
            {"target": "blink", "sources": ["eyeBlinkLeft", "eyeBlinkLeft"]},
            {"target": "aa", "sources": ["jawOpen"]},
            {"target": "smile", "sources": ["mouthSmileLeft"], "clamp": [1, 0]},
            {"target": "grin", "sources": ["mouthSmileRight"], "curve": [[0, 0], [0, 1]]},
        ],
    }


EXPECTED_PROBLEMS = [
    "colour",                                    # schema: unknown key
    "target: channel 'blink' listed twice",
    "unknown source channel 'jawOpn' (did you mean 'jawOpen'?)",
    "source 'eyeBlinkLeft' listed twice",
    "target mapped twice",
    "clamp range [1, 0] is empty",
    "'grin' is not a target channel",
    "curve x values must increase strictly",
    "without a mapping: 'ou'",
]


def test_a_map_with_several_errors_lists_every_one(tmp_path):
    rmap, problems = check_map_document(broken_map())
    assert rmap is None
    for fragment in EXPECTED_PROBLEMS:
        assert sum(fragment in p for p in problems) == 1, (fragment, problems)
    path = tmp_path / "broken.yaml"
    path.write_text(yaml.safe_dump(broken_map()))
    with pytest.raises(RetargetMapError) as info:
        load_map(path)
    assert len(info.value.problems) == len(problems) and str(path) in str(info.value)
    result = CliRunner().invoke(app, ["retarget", "check", str(path)])
    assert result.exit_code == 1
    for fragment in EXPECTED_PROBLEMS:
        assert fragment in result.output, fragment
    result = CliRunner().invoke(app, ["retarget", "check", str(path), "--json"])
    assert result.exit_code == 1 and len(json.loads(result.stdout)["problems"]) == len(problems)


def test_check_against_a_rig_file_and_a_store(tmp_path):
    (tmp_path / "rig.txt").write_text("aa\nih\nblink\nextra_shape\n")
    write_toy(tmp_path / "s.zarr", "toy", rig_description(names=("jawOpen", "eyeBlinkLeft")), n=1)
    result = CliRunner().invoke(app, ["retarget", "check", "arkit52-to-vrm1", "--target", str(tmp_path / "rig.txt"),
                                      "--store", str(tmp_path / "s.zarr"), "--json"])
    assert result.exit_code == 1
    problems = json.loads(result.stdout)["problems"]
    assert len(problems) == 3
    assert problems[0] == "rig channel(s) the map does not drive: extra_shape"
    assert problems[1].startswith("map target(s) the rig does not have: happy, angry")
    assert problems[2].startswith("source channel(s) the dataset lacks: eyeLookDownLeft, eyeLookInLeft")
    assert "jawOpen" not in problems[2] and "eyeBlinkLeft," not in problems[2]


def test_map_files_round_trip_through_yaml_and_json(tmp_path):
    rmap = load_map("arkit52-to-vrm1")
    for suffix in (".yaml", ".json"):
        path = save_map(rmap, tmp_path / f"copy{suffix}")
        again = load_map(path)
        assert again.as_document() == rmap.as_document() and again.digest == rmap.digest
    (tmp_path / "bad.yaml").write_text("format: [unclosed\n")
    with pytest.raises(RetargetMapError, match="not valid YAML"):
        load_map(tmp_path / "bad.yaml")


# ---- rig files and init --------------------------------------------------------------------------

def write_glb_rig(path: Path, names: list[str]) -> Path:
    import pygltflib as g

    base = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    blob = base.tobytes() + np.zeros_like(base).tobytes()
    doc = g.GLTF2(
        scene=0, scenes=[g.Scene(nodes=[0])], nodes=[g.Node(mesh=0)],
        meshes=[g.Mesh(primitives=[g.Primitive(attributes=g.Attributes(POSITION=0), targets=[g.Attributes(POSITION=1)] * len(names))],
                       extras={"targetNames": names})],
        accessors=[g.Accessor(bufferView=0, componentType=5126, count=3, type="VEC3", min=[0, 0, 0], max=[1, 1, 0]),
                   g.Accessor(bufferView=1, componentType=5126, count=3, type="VEC3", min=[0, 0, 0], max=[0, 0, 0])],
        bufferViews=[g.BufferView(buffer=0, byteOffset=0, byteLength=36), g.BufferView(buffer=0, byteOffset=36, byteLength=36)],
        buffers=[g.Buffer(byteLength=len(blob))],
    )
    doc.set_binary_blob(blob)
    doc.save_binary(str(path))
    return path


def write_usd_rig(path: Path, names: list[str]) -> Path:
    from pxr import Usd, UsdGeom, UsdSkel

    stage = Usd.Stage.CreateNew(str(path))
    UsdSkel.Root.Define(stage, "/Rig")
    mesh = UsdGeom.Mesh.Define(stage, "/Rig/Head")
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateBlendShapesAttr(names)
    for i, _ in enumerate(names):
        UsdSkel.BlendShape.Define(stage, f"/Rig/Head/shape{i}")
    stage.GetRootLayer().Save()
    return path


def test_rig_channel_names_from_gltf_usd_maya_and_text(tmp_path, shared_data):
    names = ["Jaw_Open", "EyeBlink_L", "EyeBlink_R", "MouthSmile_L"]
    assert read_rig_channels(write_glb_rig(tmp_path / "rig.glb", names)).names == tuple(names)
    assert read_rig_channels(write_usd_rig(tmp_path / "rig.usda", names)).names == tuple(names)
    (tmp_path / "rig.txt").write_text("# my rig\n" + "\n".join(names) + "\n\n")
    assert read_rig_channels(tmp_path / "rig.txt").names == tuple(names)
    (tmp_path / "attrs.txt").write_text("faceRig:jaw_ctrl.translateY\nfaceRig:lip_ctrl.translateX\n")
    found = read_rig_channels(tmp_path / "attrs.txt")
    assert found.kind == "maya-attributes" and found.names == ("jaw_ctrl.translateY", "lip_ctrl.translateX")
    ray = read_rig_channels(shared_data / "rig" / "RayControls.txt")  # RayControls2.txt beside it
    assert ray.kind == "maya-controls" and len(ray.names) == 192 and "." in ray.names[0]
    assert read_rig_channels("vrm1").names == NAME_SETS["vrm1"].names  # a name set serves as a target too
    (tmp_path / "dup.txt").write_text("a\nb\na\n")
    with pytest.raises(FormatError, match="line 3: 'a' repeats line 1"):
        read_rig_channels(tmp_path / "dup.txt")
    (tmp_path / "none.glb").write_bytes(b"not a glb")
    with pytest.raises(FormatError, match="none.glb"):
        read_rig_channels(tmp_path / "none.glb")


def test_init_writes_a_checkable_starter_map_and_reports_guesses(tmp_path):
    names = ["JAW_OPEN", "EyeBlink_L", "eyeBlinkRight", "mouthSmil_L", "tongue_wiggle"]
    (tmp_path / "rig.txt").write_text("\n".join(names))
    result = CliRunner().invoke(app, ["retarget", "init", "--source", "arkit52", "--target", str(tmp_path / "rig.txt"),
                                      "--out", str(tmp_path / "map.yaml"), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["counts"] == {"canonical": 2, "exact": 1, "fuzzy": 1, "none": 1}
    assert [m["target"] for m in report["guessed"]] == ["mouthSmil_L"] and report["guessed"][0]["source"] == "mouthSmileLeft"
    assert [m["target"] for m in report["unmapped"]] == ["tongue_wiggle"]
    rmap = load_map(tmp_path / "map.yaml")
    assert rmap.source_name_set == "arkit52" and rmap.target_channels == names
    assert rmap.mapping_for("JAW_OPEN").sources == [("jawOpen", 1.0)] and rmap.mapping_for("JAW_OPEN").clamp == (0.0, 1.0)
    assert rmap.mapping_for("tongue_wiggle").sources == [] and "edit me" in rmap.mapping_for("tongue_wiggle").note
    again = CliRunner().invoke(app, ["retarget", "init", "--source", "arkit52", "--target", str(tmp_path / "rig.txt"),
                                     "--out", str(tmp_path / "map.yaml")])
    assert again.exit_code != 0  # no silent overwrite


def test_init_from_a_store_and_a_maya_control_list(tmp_path):
    rig = synthetic_ray_rig()
    controls, _ = write_ray_controls(rig, tmp_path / "rig")
    write_toy(tmp_path / "s.zarr", "ray", rig_description(names=tuple(rig.channel_names[:4])), n=2)
    src = source_channels(str(tmp_path / "s.zarr"))
    assert src.names == rig.channel_names[:4] and src.name_set is None
    rmap, matches = init_map(src, read_rig_channels(controls))
    assert [m.method for m in matches[:4]] == ["exact"] * 4 and all(m.method == "none" for m in matches[4:])
    assert rmap.mapping_for(rig.channel_names[0]).clamp is None  # rig units: no [0, 1] clamp


# ---- apply ---------------------------------------------------------------------------------------

def custom_map(tmp_path: Path) -> Path:
    doc = {
        "format": "fdtools-retarget-map", "version": 1, "name": "toy-to-custom",
        "source": {"channels": ["jawOpen", "mouthClose", "eyeBlinkLeft", "browInnerUp"]},
        "target": {"name": "custom", "channels": ["Mouth_Open", "Blink_L", "Brows"]},
        "mappings": [
            {"target": "Mouth_Open", "sources": ["jawOpen", {"channel": "mouthClose", "weight": -0.5}], "gain": 2.0},
            {"target": "Blink_L", "sources": ["eyeBlinkLeft"], "clamp": [0, 1]},
            {"target": "Brows", "sources": ["browInnerUp"], "offset": 1.0},
        ],
    }
    path = tmp_path / "custom.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_apply_writes_a_new_store_with_target_channels_audio_and_splits(tmp_path):
    seqs = write_toy(tmp_path / "s.zarr", "toy", rig_description(), n=4)
    open_store(tmp_path / "s.zarr", mode="r+")["toy"].write_split("mine", {"train": [s.name for s in seqs[:3]], "test": [seqs[3].name]})
    rmap = load_map(custom_map(tmp_path))
    report = apply_map(tmp_path / "s.zarr", rmap, tmp_path / "out.zarr")
    assert report["sequences"] == 4 and report["splits_copied"] == ["mine"]
    ds = open_store(tmp_path / "out.zarr")["toy"]
    assert ds.channel_names == ["Mouth_Open", "Blink_L", "Brows"] and ds.attrs["extra"]["retarget"]["map"] == "toy-to-custom"
    assert ds.splits["mine"]["test"] == [seqs[3].name]
    for src in seqs:
        out = ds.sequence(src.name)
        x = src.frames.astype(np.float64)
        assert np.allclose(out.frames[:, 0], 2 * (x[:, 0] - 0.5 * x[:, 1]), atol=1e-6)
        assert np.allclose(out.frames[:, 1], np.clip(x[:, 2], 0, 1)) and np.allclose(out.frames[:, 2], x[:, 3] + 1)
        assert np.array_equal(out.audio, src.audio) and out.subject == src.subject and out.labels == src.labels
    from fdtools.store.validate import validate_store

    assert validate_store(tmp_path / "out.zarr") == []


def test_apply_refuses_missing_sources_unless_told_and_refuses_vertex_data(tmp_path):
    write_toy(tmp_path / "s.zarr", "toy", rig_description(names=("jawOpen", "eyeBlinkLeft")), n=2)
    rmap = load_map(custom_map(tmp_path))
    with pytest.raises(ConfigError, match="lacks: mouthClose, browInnerUp"):
        apply_map(tmp_path / "s.zarr", rmap, tmp_path / "out.zarr")
    assert not (tmp_path / "out.zarr").exists()  # nothing half-written
    report = apply_map(tmp_path / "s.zarr", rmap, tmp_path / "out.zarr", missing="zero")
    assert report["missing_sources_zeroed"] == ["mouthClose", "browInnerUp"]
    write_toy(tmp_path / "v.zarr", "mesh", vertex_description(), n=1)
    with pytest.raises(ConfigError, match="0 rig datasets"):
        apply_map(tmp_path / "v.zarr", rmap, tmp_path / "out2.zarr")


def test_apply_binds_dataset_channels_by_canonical_name(tmp_path):
    # a store of PascalCase channels takes a map written for camelCase ARKit names
    write_toy(tmp_path / "s.zarr", "toy", rig_description(names=tuple(pascal(n) for n in ARKIT_51)), n=1)
    report = apply_map(tmp_path / "s.zarr", load_map("beat51-to-arkit52"), tmp_path / "out.zarr")
    ds_in, ds_out = open_store(tmp_path / "s.zarr")["toy"], open_store(tmp_path / "out.zarr")["toy"]
    assert report["missing_sources_zeroed"] == [] and ds_out.channel_names == list(ARKIT_52)
    x, y = ds_in.sequence(ds_in.sequences[0]).frames, ds_out.sequence(ds_out.sequences[0]).frames
    assert np.array_equal(y[:, :51], np.clip(x, 0, 1)) and not y[:, 51].any()


# ---- the real Live Link Face capture: ingest -> retarget -> export -> ingest ------------------------

def test_real_live_link_capture_round_trips_exactly(tmp_path, shared_data):
    from fdtools.export import export_dataset
    from fdtools.ingest import ingest

    capture = shared_data / "livelinkface" / "S07-001.csv"
    src = tmp_path / "take"
    src.mkdir()
    shutil.copy(capture, src / capture.name)
    ingest("livelink", src, tmp_path / "a.zarr", name="llf")
    apply_map(tmp_path / "a.zarr", load_map("arkit52-to-livelink"), tmp_path / "b.zarr")
    retargeted = open_store(tmp_path / "b.zarr")["llf"]
    assert retargeted.channel_names == list(LLF_VALUE_COLUMNS)
    export_dataset(retargeted, "livelink", tmp_path / "export")
    exported = tmp_path / "export" / "S07-001.csv"
    ingest("livelink", tmp_path / "export", tmp_path / "c.zarr", name="llf")
    first, last = open_store(tmp_path / "a.zarr")["llf"], open_store(tmp_path / "c.zarr")["llf"]
    assert last.channel_names == first.channel_names and len(first.channel_names) == 61
    a, c = first.sequence("S07-001"), last.sequence("S07-001")
    assert a.n_frames == c.n_frames == 2030 and a.fps == c.fps == 30.0  # 2028 rows + 2 dropped rows ingest fills
    assert np.array_equal(a.valid, c.valid) and int((a.valid == 0).sum()) == 2
    assert np.array_equal(a.frames, c.frames)  # exact on every one of the 61 channels
    assert np.array_equal(a.timestamps, c.timestamps)
    assert exported.read_bytes() == capture.read_bytes()  # even the file comes back byte for byte
