"""Synthetic rig trees (BEAT, UUDaMM Maya, Live Link Face) and the control -> channel model."""

from __future__ import annotations

import csv
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from fdtools.formats.beat import read_emotion_csv, read_semantic_txt, read_textgrid_tiers
from fdtools.rigs.arkit import ARKIT_52, F51_ORDER, HEAD_EYE_ROTATIONS, LLF_VALUE_COLUMNS, arkit_channel_groups
from fdtools.rigs.ray import parse_ray_controls, ray_channel_groups, synthetic_ray_rig
from fdtools.synth import get_synth
from fdtools.synth import beat as synth_beat
from fdtools.synth import livelink as synth_livelink
from fdtools.synth import maya as synth_maya
from fdtools.synth.rig_model import RigStyle, arkit_weights, ray_channels
from fdtools.synth.signals import MOUTH_CONTROLS, UPPER_CONTROLS, Performance, SpeakerStyle, perform

# formats.md section 7: the header of a real Live Link Face export.
LLF_HEADER = (
    "Timecode,BlendShapeCount,EyeBlinkLeft,EyeLookDownLeft,EyeLookInLeft,EyeLookOutLeft,EyeLookUpLeft,EyeSquintLeft,"
    "EyeWideLeft,EyeBlinkRight,EyeLookDownRight,EyeLookInRight,EyeLookOutRight,EyeLookUpRight,EyeSquintRight,"
    "EyeWideRight,JawForward,JawRight,JawLeft,JawOpen,MouthClose,MouthFunnel,MouthPucker,MouthRight,MouthLeft,"
    "MouthSmileLeft,MouthSmileRight,MouthFrownLeft,MouthFrownRight,MouthDimpleLeft,MouthDimpleRight,MouthStretchLeft,"
    "MouthStretchRight,MouthRollLower,MouthRollUpper,MouthShrugLower,MouthShrugUpper,MouthPressLeft,MouthPressRight,"
    "MouthLowerDownLeft,MouthLowerDownRight,MouthUpperUpLeft,MouthUpperUpRight,BrowDownLeft,BrowDownRight,BrowInnerUp,"
    "BrowOuterUpLeft,BrowOuterUpRight,CheekPuff,CheekSquintLeft,CheekSquintRight,NoseSneerLeft,NoseSneerRight,TongueOut,"
    "HeadYaw,HeadPitch,HeadRoll,LeftEyeYaw,LeftEyePitch,LeftEyeRoll,RightEyeYaw,RightEyePitch,RightEyeRoll"
)


def shared_data() -> Path:
    return Path(os.environ.get("FDTOOLS_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))


@pytest.mark.parametrize("name", ["beat", "maya", "livelink"])
def test_registry_and_defaults(name):
    write, defaults = get_synth(name)
    assert callable(write) and set(defaults) == {"subjects", "sentences", "seconds", "vertices", "seed"}
    assert defaults["vertices"] is None and defaults["seed"] == 0


def test_small_defaults_and_real_sized_full():
    assert synth_beat.FULL["subjects"] == 30 and synth_beat.FULL["sentences"] == 118
    assert synth_maya.FULL["subjects"] == 2 and synth_maya.FULL["sentences"] == 2537
    for module in (synth_beat, synth_maya):
        d = module.DEFAULTS
        assert d["subjects"] * d["sentences"] * d["seconds"] <= 60, "the default tree is a quick sample"


# ---- the control -> channel model ----------------------------------------------------------------


@pytest.fixture(scope="module")
def performance() -> Performance:
    return perform(4.0, 60, np.random.default_rng(0), SpeakerStyle())


def _with(perf: Performance, zeroed: tuple[str, ...]) -> Performance:
    controls = {k: (np.zeros_like(v) if k in zeroed else v) for k, v in perf.controls.items()}
    return Performance(audio=perf.audio, sample_rate=perf.sample_rate, fps=perf.fps, controls=controls)


def test_arkit_mouth_follows_mouth_controls_and_upper_face_is_independent(performance):
    names = list(ARKIT_52) + list(HEAD_EYE_ROTATIONS)
    style = RigStyle()
    groups = arkit_channel_groups(ARKIT_52)
    mouth = [names.index(n) for n in groups["mouth"]]
    upper = [names.index(n) for n in groups["upper_face"]]
    full = arkit_weights(performance, style, names)
    assert full.shape == (240, 61) and full.dtype == np.float32
    assert full[:, :52].min() >= 0.0 and full[:, :52].max() <= 1.0
    no_mouth = arkit_weights(_with(performance, MOUTH_CONTROLS), style, names)
    no_upper = arkit_weights(_with(performance, UPPER_CONTROLS), style, names)
    np.testing.assert_array_equal(no_mouth[:, upper], full[:, upper])  # upper face ignores the audio controls
    np.testing.assert_array_equal(no_upper[:, mouth], full[:, mouth])  # the mouth ignores blinks, brows, gaze
    assert np.abs(no_mouth[:, mouth] - full[:, mouth]).max() > 0.1
    c = performance.controls
    assert np.corrcoef(full[:, names.index("jawOpen")], c["jaw_open"])[0, 1] > 0.99
    assert np.corrcoef(full[:, names.index("mouthPucker")], c["lip_round"])[0, 1] > 0.99
    assert np.corrcoef(full[:, names.index("mouthSmileLeft")], c["lip_spread"])[0, 1] > 0.99
    assert np.corrcoef(full[:, names.index("mouthPressLeft")], c["lip_press"])[0, 1] > 0.99
    assert np.corrcoef(full[:, names.index("eyeBlinkLeft")], c["blink_left"])[0, 1] > 0.99


def test_subject_gains_change_the_mouth(performance):
    a = arkit_weights(performance, RigStyle(jaw=0.8), ["jawOpen"])
    b = arkit_weights(performance, RigStyle(jaw=1.2), ["jawOpen"])
    assert b.mean() > a.mean() * 1.2
    with pytest.raises(KeyError, match="viseme"):
        arkit_weights(performance, RigStyle(), ["viseme_aa"])


def test_ray_channels_regions(performance):
    rig = synthetic_ray_rig()
    groups = ray_channel_groups(rig.channel_names)
    mouth = [rig.channel_names.index(n) for n in groups["mouth"]]
    upper = [rig.channel_names.index(n) for n in groups["upper_face"]]
    style = RigStyle(rest_scale=1.0)
    full = ray_channels(performance, rig, style)
    assert full.shape == (240, 192) and full.dtype == np.float32
    no_mouth = ray_channels(_with(performance, MOUTH_CONTROLS), rig, style)
    no_upper = ray_channels(_with(performance, UPPER_CONTROLS), rig, style)
    np.testing.assert_array_equal(no_mouth[:, upper], full[:, upper])
    np.testing.assert_array_equal(no_upper[:, mouth], full[:, mouth])
    jaw = full[:, rig.channel_names.index("ray_ac_cn_jaw.rotateX")]
    assert np.corrcoef(jaw, performance.controls["jaw_open"])[0, 1] > 0.95
    assert 1.0 < np.abs(full).max() < 100.0  # rig units: a few units, rotations in degrees
    rest_a = ray_channels(_with(performance, MOUTH_CONTROLS + UPPER_CONTROLS), rig, style)[0]
    assert np.std(rest_a) > 0.5  # every channel has its own rest offset


# ---- BEAT tree -------------------------------------------------------------------------------------


def test_take_ids_cover_emotion_boundaries():
    assert synth_beat.take_ids(5) == [64, 65, 72, 73, 118]
    assert synth_beat.take_ids(118) == list(range(1, 119))
    with pytest.raises(ValueError):
        synth_beat.take_ids(0)


def test_beat_tree_is_byte_compatible(tmp_path):
    summary = synth_beat.write(tmp_path, subjects=2, sentences=3, seconds=2.0, vertices=None, seed=0)
    assert summary["takes"] == 6 and summary["shuffled_names_take"] == "1_wayne_0_64_64"
    assert sorted(p.name for p in (tmp_path / "2").iterdir()) == sorted(
        f"2_scott_0_{i}_{i}{ext}" for i in (64, 65, 72) for ext in (".json", ".wav", ".csv", ".txt", ".TextGrid")
    )
    data = json.loads((tmp_path / "2" / "2_scott_0_65_65.json").read_text())
    assert set(data) == {"names", "frames"} and data["names"] == list(F51_ORDER)
    assert len(data["frames"]) == 120
    assert all(set(f) == {"weights", "time"} and len(f["weights"]) == 51 for f in data["frames"])
    assert [f["time"] for f in data["frames"][:3]] == [0.0, round(1 / 60, 6), round(2 / 60, 6)]
    weights = np.array([f["weights"] for f in data["frames"]])
    assert weights.min() >= 0.0 and weights.max() <= 1.0 and weights[:, F51_ORDER.index("jawOpen")].max() > 0.1
    shuffled = json.loads((tmp_path / "1" / "1_wayne_0_64_64.json").read_text())
    assert shuffled["names"] != list(F51_ORDER) and sorted(shuffled["names"]) == list(F51_ORDER)
    info = sf.info(str(tmp_path / "2" / "2_scott_0_65_65.wav"))
    assert (info.samplerate, info.channels, info.subtype, info.frames) == (16000, 1, "PCM_16", 32000)
    emotion = read_emotion_csv(tmp_path / "2" / "2_scott_0_65_65.csv")
    assert [s["label"] for s in emotion] == ["happiness", "happiness"] and emotion[-1]["end"] == 2.0
    rows = (tmp_path / "2" / "2_scott_0_65_65.txt").read_text().splitlines()
    assert all(len(r.split("\t")) == 6 for r in rows)
    assert len(read_semantic_txt(tmp_path / "2" / "2_scott_0_65_65.txt")) == len(rows)
    tiers = read_textgrid_tiers(tmp_path / "2" / "2_scott_0_65_65.TextGrid")
    assert list(tiers) == ["words"] and tiers["words"][-1][1] == 2.0


def test_beat_writer_is_deterministic_and_speakers_differ(tmp_path):
    for name in ("a", "b"):
        synth_beat.write(tmp_path / name, subjects=2, sentences=1, seconds=2.0, vertices=None, seed=7, annotations=False)
    first = (tmp_path / "a" / "1" / "1_wayne_0_64_64.json").read_bytes()
    assert first == (tmp_path / "b" / "1" / "1_wayne_0_64_64.json").read_bytes()
    assert (tmp_path / "a" / "1" / "1_wayne_0_64_64.wav").read_bytes() == (tmp_path / "b" / "1" / "1_wayne_0_64_64.wav").read_bytes()
    assert not (tmp_path / "a" / "1" / "1_wayne_0_64_64.csv").exists()
    voices = [sf.read(str(tmp_path / "a" / s / f"{s}_{n}_0_64_64.wav"))[0] for s, n in (("1", "wayne"), ("2", "scott"))]
    assert not np.allclose(voices[0], voices[1])


def test_beat_conversation_takes(tmp_path):
    synth_beat.write(tmp_path, subjects=1, sentences=1, seconds=2.0, vertices=None, seed=0, conversation_takes=2, annotations=False)
    assert sorted(p.stem for p in (tmp_path / "1").glob("*.json")) == ["1_wayne_0_64_64", "1_wayne_1_1_1", "1_wayne_1_2_2"]


# ---- Maya tree -------------------------------------------------------------------------------------


def test_maya_tree_layout(tmp_path):
    summary = synth_maya.write(tmp_path, subjects=1, sentences=2, seconds=2.0, vertices=None, seed=0)
    assert summary["channels"] == 192 and summary["controls"] == 88 and summary["takes"] == 2
    take1 = tmp_path / "2019-01-01" / "Session1" / "Take1" / "head_1"
    assert sorted(p.name for p in take1.iterdir()) == [
        "head_1.wav", "head_1_0-119-v2-60fps.csv", "head_1_0-29-v2.csv", "head_1_0-59.csv", "head_1_30-59-v2.csv",
    ]  # fmt: skip
    take2 = sorted(p.name for p in (tmp_path / "2019-01-01" / "Session1" / "Take2" / "head_1").glob("*.csv"))
    assert take2 == ["head_1_0-19-v2.csv", "head_1_20-39-v2.csv", "head_1_40-59-v2.csv"]
    lines = (take1 / "head_1_0-29-v2.csv").read_text().splitlines()
    assert lines[-1] == "#EOF" and len(lines) == 31
    assert all(len(line.split(",")) == 192 for line in lines[:-1])
    assert all(re.fullmatch(r"-?\d+\.\d{6}", v) for v in lines[0].split(","))
    assert len((take1 / "head_1_0-119-v2-60fps.csv").read_text().splitlines()) == 121
    assert sf.info(str(take1 / "head_1.wav")).samplerate == 48000
    controls = (tmp_path / "RayControls.txt").read_text().splitlines()
    assert len(controls) == 89 and controls[-1] == "#EOF"
    assert all(re.fullmatch(r"[A-Za-z]+_Ray_\d{4}_\d{2}_\d{2}:ray_ac_(lf|rt|cn)_\w+", c) for c in controls[:-1])
    rig = parse_ray_controls(tmp_path / "RayControls.txt", tmp_path / "RayControls2.txt")
    assert rig == synthetic_ray_rig()


def test_maya_synthetic_lists_match_the_real_structure(tmp_path):
    folder = shared_data() / "rig"
    if not (folder / "RayControls.txt").is_file():
        pytest.skip("shared data (rig/RayControls*.txt) not available")
    real = parse_ray_controls(folder / "RayControls.txt", folder / "RayControls2.txt")
    synthetic = synthetic_ray_rig()
    assert len(synthetic.controls) == len(real.controls) and synthetic.n_channels == real.n_channels
    assert synthetic.attribute_counts() == real.attribute_counts()
    assert [len(a) for a in synthetic.attributes] == [len(a) for a in real.attributes]
    assert [c.split("_")[2] for c in synthetic.controls] == [c.split("_")[2] for c in real.controls]  # lf/rt/cn blocks


# ---- Live Link Face tree -------------------------------------------------------------------------


def test_livelink_tree_matches_the_real_header(tmp_path):
    synth_livelink.write(tmp_path, subjects=1, sentences=1, seconds=2.0, vertices=None, seed=0)
    path = tmp_path / "performer1" / "S01-001.csv"
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    assert ",".join(rows[0]) == LLF_HEADER and rows[0][2:] == list(LLF_VALUE_COLUMNS)
    real = shared_data() / "livelinkface" / "S07-001.csv"
    if real.is_file():
        assert path.read_text().splitlines()[0] == real.read_text().splitlines()[0]
    assert len(rows) == 61 and all(len(r) == 63 for r in rows)
    assert all(r[1] == "61" for r in rows[1:])
    assert all(re.fullmatch(r"-?\d\.\d{10}", v) for v in rows[1][2:])
    frames = [float(r[0].split(":")[3]) for r in rows[1:4]]
    assert all(re.fullmatch(r"\d{2}:\d{2}:\d{2}:\d{2}\.\d{3}", r[0]) for r in rows[1:])
    steps = np.diff(frames)
    assert np.all((np.abs(steps - 2.0) < 0.002) | (np.abs(steps + 58.0) < 0.002))  # FF steps by 2 (60 base, 30 fps)
    assert sf.info(str(path.with_suffix(".wav"))).samplerate == 16000


def test_livelink_variants(tmp_path):
    synth_livelink.write(tmp_path / "v", subjects=1, sentences=1, seconds=2.0, vertices=None, seed=0, variant="blendshapecount")
    header = (tmp_path / "v" / "performer1" / "S01-001.csv").read_text().splitlines()[0]
    assert header == LLF_HEADER.replace("BlendShapeCount", "BlendshapeCount")
    synth_livelink.write(tmp_path / "f", subjects=1, sentences=1, seconds=2.0, vertices=None, seed=0, variant="facediffuser51")
    lines = (tmp_path / "f" / "performer1" / "S01-001.csv").read_text().splitlines()
    columns = lines[0].split(",")
    assert len(columns) == 53 and columns[2] == "BrowDownLeft" and "TongueOut" not in columns and "HeadYaw" not in columns
    assert lines[1].startswith("00:00:00:00.000,51,") and lines[2].startswith("00:00:00:02.000,51,")
    with pytest.raises(ValueError, match="variant"):
        synth_livelink.write(tmp_path / "x", subjects=1, sentences=1, seconds=2.0, vertices=None, seed=0, variant="nope")
