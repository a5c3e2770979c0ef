"""ARKit name tables and canonicalisation, and the Ray-rig control lists (fdtools.rigs)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from fdtools.errors import FormatError
from fdtools.rigs import name_permutation
from fdtools.rigs.arkit import (
    ARKIT_51,
    ARKIT_52,
    F51_ORDER,
    HEAD_EYE_ROTATIONS,
    LLF_52,
    LLF_VALUE_COLUMNS,
    MEDIAPIPE_ORDER,
    UnknownChannelNameError,
    arkit_channel_groups,
    canonical_arkit_name,
    canonical_rotation_name,
    canonicalize_names,
)
from fdtools.rigs.ray import (
    RayRig,
    generic_channel_names,
    parse_ray_controls,
    ray_channel_groups,
    synthetic_ray_rig,
    write_ray_controls,
)


def shared_data() -> Path:
    return Path(os.environ.get("FDTOOLS_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))


# ---- ARKit tables ------------------------------------------------------------------------------


def test_arkit_tables_sizes_and_orders():
    assert len(ARKIT_52) == len(set(ARKIT_52)) == 52
    assert ARKIT_51 == ARKIT_52[:51] and "tongueOut" not in ARKIT_51
    assert ARKIT_52[0] == "eyeBlinkLeft" and ARKIT_52[17] == "jawOpen" and ARKIT_52[48] == "cheekSquintRight"
    # formats.md section 6.1 columns MP and F51
    assert MEDIAPIPE_ORDER[0] == "_neutral" and len(MEDIAPIPE_ORDER) == 52
    assert MEDIAPIPE_ORDER.index("eyeBlinkLeft") == 9
    assert MEDIAPIPE_ORDER.index("jawOpen") == 25
    assert MEDIAPIPE_ORDER.index("noseSneerRight") == 51
    assert F51_ORDER.index("jawOpen") == 24 and F51_ORDER.index("mouthClose") == 26
    assert F51_ORDER.index("browDownLeft") == 0 and F51_ORDER.index("mouthUpperUpRight") == 48


def test_llf_order_swaps_jaw_and_mouth_left_right():
    assert LLF_52.index("JawRight") == 15 and LLF_52.index("JawLeft") == 16
    assert LLF_52.index("MouthRight") == 21 and LLF_52.index("MouthLeft") == 22
    assert LLF_52[0] == "EyeBlinkLeft" and LLF_52[-1] == "TongueOut"
    assert len(LLF_VALUE_COLUMNS) == 61 and LLF_VALUE_COLUMNS[52] == "HeadYaw" and LLF_VALUE_COLUMNS[-1] == "RightEyeRoll"


@pytest.mark.parametrize(
    "raw, canonical",
    [
        ("eyeBlinkLeft", "eyeBlinkLeft"),
        ("EyeBlinkLeft", "eyeBlinkLeft"),
        ("eyeBlink_L", "eyeBlinkLeft"),
        ("browDown_R", "browDownRight"),
        ("mouthUpperUp_L", "mouthUpperUpLeft"),
        ("noseSneer_L", "noseSneerLeft"),
        ("EYE_BLINK_LEFT", "eyeBlinkLeft"),
        ("MOUTH_SMILE_R", "mouthSmileRight"),
        ("mouseRight", "mouthRight"),
        ("BrowInnerUp", "browInnerUp"),
        ("  jawOpen ", "jawOpen"),
        ("TongueOut", "tongueOut"),
        ("cheekpuff", "cheekPuff"),
    ],
)
def test_canonical_arkit_name_variants(raw, canonical):
    assert canonical_arkit_name(raw) == canonical


@pytest.mark.parametrize("bad", ["_neutral", "viseme_aa", "mouthOpen", "eyesClosed", "HeadYaw", "", "eyeBlink"])
def test_canonical_arkit_name_rejects_other_bases(bad):
    with pytest.raises(UnknownChannelNameError) as info:
        canonical_arkit_name(bad)
    assert repr(bad) in str(info.value)


def test_rotation_names():
    assert canonical_rotation_name("HeadYaw") == "headYaw"
    assert canonical_rotation_name("HEAD_PITCH") == "headPitch"
    assert canonical_rotation_name("RightEyeRoll") == "rightEyeRoll"
    with pytest.raises(UnknownChannelNameError):
        canonical_rotation_name("EyeBlinkLeft")
    names, unknown = canonicalize_names(["HeadYaw", "JawLeft", "Foo"], rotations=True)
    assert names == ["headYaw", "jawLeft", ""] and unknown == ["Foo"]


def test_channel_groups_partition_the_52_names():
    groups = arkit_channel_groups(ARKIT_52)
    mouth, upper = set(groups["mouth"]), set(groups["upper_face"])
    assert mouth.isdisjoint(upper) and mouth | upper == set(ARKIT_52)
    assert len(mouth) == 29 and len(upper) == 23
    assert {"jawOpen", "mouthClose", "cheekPuff", "tongueOut"} <= mouth
    assert {"cheekSquintLeft", "noseSneerRight", "eyeBlinkLeft", "browInnerUp"} <= upper
    assert groups["jaw"] == ["jawForward", "jawLeft", "jawRight", "jawOpen"]
    assert groups["brows"] == ["browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight"]
    assert len(groups["eyes"]) == 14
    assert "head_eye_rotation" not in groups
    with_rotations = arkit_channel_groups(list(ARKIT_51) + list(HEAD_EYE_ROTATIONS))
    assert with_rotations["head_eye_rotation"] == list(HEAD_EYE_ROTATIONS)
    assert "tongueOut" not in with_rotations["mouth"]


def test_name_permutation():
    index, missing, extra = name_permutation(["b", "c", "a", "x"], ["a", "b", "c"])
    assert index.tolist() == [2, 0, 1] and missing == [] and extra == ["x"]
    frames = np.array([[2.0, 3.0, 1.0, 9.0]])
    assert frames[:, index].tolist() == [[1.0, 2.0, 3.0]]
    _, missing, _ = name_permutation(["a"], ["a", "z"])
    assert missing == ["z"]
    with pytest.raises(ValueError, match="twice"):
        name_permutation(["a", "a"], ["a"])


# ---- Ray rig -----------------------------------------------------------------------------------


def test_synthetic_rig_has_the_release_structure():
    rig = synthetic_ray_rig()
    assert len(rig.controls) == 88 and rig.n_channels == 192 and len(rig.channel_names) == 192
    assert rig.attribute_counts() == {"translateX": 71, "translateY": 83, "translateZ": 30, "rotateX": 5, "rotateY": 3}
    assert all(c.startswith(("ray_ac_lf_", "ray_ac_rt_", "ray_ac_cn_")) for c in rig.controls)
    groups = rig.channel_groups()
    assert "other" not in groups
    assert len(groups["mouth"]) + len(groups["upper_face"]) == 192
    assert "ray_ac_cn_jaw.rotateX" in groups["jaw"] and "ray_ac_cn_jaw.rotateX" in groups["mouth"]
    assert "ray_ac_lf_brow1.translateY" in groups["brows"] and "ray_ac_lf_eyeball.rotateX" in groups["eyes"]


def test_control_lists_round_trip(tmp_path):
    rig = synthetic_ray_rig()
    controls, attributes = write_ray_controls(rig, tmp_path)
    text = controls.read_text()
    assert text.splitlines()[0] == "Synthetic_Ray_2000_01_01:ray_ac_lf_eyesocket_inner"
    assert text.endswith("\n#EOF") and attributes.read_text().endswith("\n#EOF")
    parsed = parse_ray_controls(controls, attributes)
    assert parsed == rig
    assert parsed.namespace == "Synthetic_Ray_2000_01_01" and ":" not in "".join(parsed.channel_names)


def _write_lists(folder: Path, controls: str, attributes: str) -> tuple[Path, Path]:
    c, a = folder / "RayControls.txt", folder / "RayControls2.txt"
    c.write_text(controls)
    a.write_text(attributes)
    return c, a


def test_control_lists_without_namespace_or_eof(tmp_path):
    c, a = _write_lists(tmp_path, "jaw\nlip_upper\n", "rotateX\ntranslateY translateZ\n")
    rig = parse_ray_controls(c, a)
    assert rig.namespace is None and rig.channel_names == ["jaw.rotateX", "lip_upper.translateY", "lip_upper.translateZ"]


@pytest.mark.parametrize(
    "controls, attributes, culprit, problem",
    [
        ("ns:a\nns:b\n#EOF", "translateX\n#EOF", "RayControls2.txt", "1 attribute lines"),
        ("ns:a\nns:a\n#EOF", "translateX\ntranslateY\n#EOF", "RayControls.txt", "listed twice"),
        ("ns:a\nother:b\n#EOF", "translateX\ntranslateY\n#EOF", "RayControls.txt", "several namespaces"),
        ("ns:a\n#EOF\nns:b", "translateX\n#EOF", "RayControls.txt", "after #EOF"),
        ("ns:a b\n#EOF", "translateX\n#EOF", "RayControls.txt", "invalid control name"),
        ("ns:a\n#EOF", "translate-X\n#EOF", "RayControls2.txt", "invalid attribute"),
    ],
)
def test_bad_control_lists(tmp_path, controls, attributes, culprit, problem):
    c, a = _write_lists(tmp_path, controls, attributes)
    with pytest.raises(FormatError) as info:
        parse_ray_controls(c, a)
    message = str(info.value)
    assert "\n" not in message and problem in message and message.startswith(str(tmp_path / culprit))


def test_missing_control_list_names_the_file(tmp_path):
    with pytest.raises(FormatError, match="RayControls.txt: file not found"):
        parse_ray_controls(tmp_path / "RayControls.txt", tmp_path / "RayControls2.txt")


def test_generic_names():
    names = generic_channel_names(192)
    assert names[0] == "ch000" and names[-1] == "ch191" and len(set(names)) == 192
    assert generic_channel_names(1200)[-1] == "ch1199"


def test_groups_fall_back_to_other():
    groups = ray_channel_groups(["ray_ac_cn_jaw.rotateX", "mystery.translateX"])
    assert groups == {"mouth": ["ray_ac_cn_jaw.rotateX"], "jaw": ["ray_ac_cn_jaw.rotateX"], "other": ["mystery.translateX"]}


def test_real_ray_control_lists():
    folder = shared_data() / "rig"
    if not (folder / "RayControls.txt").is_file():
        pytest.skip("shared data (rig/RayControls*.txt) not available")
    rig = parse_ray_controls(folder / "RayControls.txt", folder / "RayControls2.txt")
    assert isinstance(rig, RayRig)
    assert len(rig.controls) == 88 and rig.n_channels == 192
    assert rig.attribute_counts() == {"translateY": 83, "translateX": 71, "translateZ": 30, "rotateX": 5, "rotateY": 3}
    assert rig.namespace == "CGTarian_Ray_2018_10_02"
    assert rig.channel_names[0] == "ray_ac_lf_eyesocket_in.translateX"
    assert rig.channel_names[-1] == "ray_ac_cn_lowlip.translateZ"
    groups = rig.channel_groups()
    assert "other" not in groups and len(groups["mouth"]) + len(groups["upper_face"]) == 192
    assert set(groups["mouth"]).isdisjoint(groups["upper_face"])
    assert {"ray_ac_cn_jaw.rotateX", "ray_ac_lf_mouthcorner.translateX", "ray_ac_cn_nosetip.translateY"} <= set(groups["mouth"])
    assert {"ray_ac_lf_eyebrows1.translateX", "ray_ac_rt_upperlid.translateY", "ray_ac_lf_eyeball.rotateY"} <= set(groups["upper_face"])
    # the synthetic rig mirrors the real group sizes
    synthetic = synthetic_ray_rig().channel_groups()
    assert {k: len(v) for k, v in synthetic.items()} == {k: len(v) for k, v in groups.items()}
