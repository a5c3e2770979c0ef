"""Rig readers (BEAT json, UUDaMM Maya CSV, Live Link Face CSV) on synthetic trees and the real LLF take."""

from __future__ import annotations

import csv
import json
import os
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest

from fdtools.errors import FdtoolsDataWarning, FormatError
from fdtools.formats import get_reader
from fdtools.formats.beat import emotion_of_take, parse_take_name, read_textgrid_tiers
from fdtools.formats.livelink import parse_timecode
from fdtools.rigs.arkit import ARKIT_51, ARKIT_52, F51_ORDER, HEAD_EYE_ROTATIONS, LLF_52
from fdtools.rigs.ray import synthetic_ray_rig
from fdtools.synth import beat as synth_beat
from fdtools.synth import livelink as synth_livelink
from fdtools.synth import maya as synth_maya


def shared_data() -> Path:
    return Path(os.environ.get("FDTOOLS_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))


def one_line_error(info: pytest.ExceptionInfo, path: Path, *fragments: str) -> None:
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: "), message
    for fragment in fragments:
        assert fragment in message, message


# ---- BEAT --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def beat_tree(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("beat") / "beat_english_v0.2.1"
    synth_beat.write(root, subjects=2, sentences=5, seconds=2.0, vertices=None, seed=3, conversation_takes=1)
    return root


@pytest.fixture
def beat_copy(beat_tree, tmp_path) -> Path:
    return Path(shutil.copytree(beat_tree, tmp_path / "beat"))


@pytest.mark.parametrize(
    "take, emotion",
    [(1, "neutral"), (64, "neutral"), (65, "happiness"), (72, "happiness"), (73, "anger"), (80, "anger"),
     (81, "sadness"), (86, "sadness"), (87, "contempt"), (94, "contempt"), (95, "surprise"), (102, "surprise"),
     (103, "fear"), (110, "fear"), (111, "disgust"), (118, "disgust"), (0, None), (119, None)],
)  # fmt: skip
def test_beat_emotion_ranges_are_inclusive(take, emotion):
    assert emotion_of_take(take) == emotion


def test_beat_take_name_parsing():
    labels = parse_take_name("5_catherine_0_9_9")
    assert labels["speaker_id"] == 5 and labels["speaker_name"] == "catherine"  # from the name, no table
    assert labels["language"] == "en" and labels["type"] == "speech" and labels["emotion"] == "neutral"
    assert parse_take_name("12_zhao_3_4_4")["language"] == "zh" and parse_take_name("12_zhao_3_4_4")["type"] == "conversation"
    assert parse_take_name("15_carlos_4_70_70")["language"] == "es" and parse_take_name("15_carlos_4_70_70")["emotion"] == "happiness"
    assert parse_take_name("17_itoi_7_1_1")["language"] == "ja" and parse_take_name("17_itoi_7_1_1")["emotion"] == "neutral"
    assert parse_take_name("1_wayne_0_1_8")["emotion"] == "neutral"  # a multi-id take inside one block
    assert parse_take_name("1_wayne_0_60_70")["emotion"] is None  # spans two blocks
    assert parse_take_name("1_wayne_8_1_1") is None and parse_take_name("notes") is None


def test_beat_describe_and_items(beat_tree):
    reader = get_reader("beat")(beat_tree)
    desc = reader.describe()
    assert desc.kind == "rig" and desc.fps == 60.0 and desc.units == "unitless"
    assert desc.channel_names == list(ARKIT_51)
    assert len(desc.channel_groups["mouth"]) + len(desc.channel_groups["upper_face"]) == 51
    items = reader.items()
    names = [it.name for it in items]
    assert names == sorted(names) and len(names) == 12
    assert "1_wayne_0_64_64" in names and "2_scott_1_1_1" in names
    first = next(it for it in items if it.name == "1_wayne_0_65_65")
    assert first.subject == "1" and first.paths == ("1/1_wayne_0_65_65.json", "1/1_wayne_0_65_65.wav")


def test_beat_load_keeps_60fps_and_time(beat_tree):
    reader = get_reader("beat")(beat_tree)
    item = next(it for it in reader.items() if it.name == "2_scott_0_73_73")
    seq = reader.load(item)
    assert seq.frames.shape == (120, 51) and seq.frames.dtype == np.float32 and seq.fps == 60.0
    np.testing.assert_allclose(seq.timestamps, np.arange(120) / 60.0, atol=1e-6)
    assert seq.notes["time_max_deviation_s"] < 1e-5 and "time_irregular" not in seq.notes
    assert seq.audio.dtype == np.float32 and seq.audio_source_rate == 16000 and seq.audio.shape == (32000,)
    assert seq.labels["emotion"] == "anger" and seq.labels["emotional"] is True and seq.labels["speaker_name"] == "scott"
    assert seq.frames.min() >= 0.0 and seq.frames.max() <= 1.0
    assert seq.source_file == "2/2_scott_0_73_73.json" and len(seq.source_sha256) == 64


def test_beat_emotion_labels_at_block_boundaries(beat_tree):
    reader = get_reader("beat")(beat_tree, types="speech", speakers="1")
    expected = {"1_wayne_0_64_64": "neutral", "1_wayne_0_65_65": "happiness", "1_wayne_0_72_72": "happiness",
                "1_wayne_0_73_73": "anger", "1_wayne_0_118_118": "disgust"}  # fmt: skip
    items = reader.items()
    assert [it.name for it in items] == sorted(expected)
    for item in items:
        assert reader.load(item).labels["emotion"] == expected[item.name]


def test_beat_remaps_the_shuffled_take_by_name(beat_tree):
    stem = "1_wayne_0_64_64"  # the writer shuffles the first take of the first speaker
    data = json.loads((beat_tree / "1" / f"{stem}.json").read_text())
    assert data["names"] != list(F51_ORDER) and sorted(data["names"]) == sorted(F51_ORDER)
    raw = np.array([f["weights"] for f in data["frames"]], dtype=np.float32)
    reader = get_reader("beat")(beat_tree)
    seq = reader.load(next(it for it in reader.items() if it.name == stem))
    for j, name in enumerate(ARKIT_51):
        np.testing.assert_array_equal(seq.frames[:, j], raw[:, data["names"].index(name)])
    assert seq.notes["source_channel_order"] == data["names"]
    # and a take in the presumed alphabetical order lands in the same canonical columns
    other = json.loads((beat_tree / "1" / "1_wayne_0_65_65.json").read_text())
    assert other["names"] == list(F51_ORDER)
    seq2 = reader.load(next(it for it in reader.items() if it.name == "1_wayne_0_65_65"))
    jaw = np.array([f["weights"][F51_ORDER.index("jawOpen")] for f in other["frames"]], dtype=np.float32)
    np.testing.assert_array_equal(seq2.frames[:, ARKIT_51.index("jawOpen")], jaw)


def test_beat_filters(beat_copy):
    src = beat_copy / "2" / "2_scott_0_64_64"
    for suffix in (".json", ".wav"):
        shutil.copy(src.with_suffix(suffix), beat_copy / "2" / f"2_scott_2_64_64{suffix}")
    make = get_reader("beat")
    assert [it.name for it in make(beat_copy, languages="zh").items()] == ["2_scott_2_64_64"]
    assert len(make(beat_copy, languages="en,zh").items()) == 13
    assert [it.name for it in make(beat_copy, types="conversation").items()] == ["1_wayne_1_1_1", "2_scott_1_1_1"]
    assert {it.subject for it in make(beat_copy, speakers="2").items()} == {"2"}
    with pytest.raises(ValueError, match="unknown languages"):
        make(beat_copy, languages="fr")
    with pytest.raises(TypeError):
        make(beat_copy, fps=30)


def test_beat_channels_arkit52(beat_copy):
    path = beat_copy / "1" / "1_wayne_0_65_65.json"
    reader = get_reader("beat")(beat_copy, channels="arkit52")
    assert reader.describe().channel_names == list(ARKIT_52)
    item = next(it for it in reader.items() if it.name == path.stem)
    with pytest.raises(FormatError) as info:
        reader.load(item)
    one_line_error(info, path, "missing blendshape(s) ['tongueOut']")
    data = json.loads(path.read_text())
    data["names"].append("tongueOut")
    for k, frame in enumerate(data["frames"]):
        frame["weights"].append(0.5 if k % 2 else 0.25)
    path.write_text(json.dumps(data))
    seq = reader.load(item)
    assert seq.frames.shape[1] == 52 and seq.frames[:4, 51].tolist() == [0.25, 0.5, 0.25, 0.5]
    # the default 51-channel set drops tongueOut and says so
    seq51 = get_reader("beat")(beat_copy).load(item)
    assert seq51.frames.shape[1] == 51 and seq51.notes["dropped_channels"] == ["tongueOut"]


def _edit_json(path: Path, edit) -> None:
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))


@pytest.mark.parametrize(
    "edit, fragments",
    [
        (lambda d: d["names"].__setitem__(3, "mouthOpen"), ("unknown blendshape name(s) ['mouthOpen']",)),
        (lambda d: d["names"].__setitem__(3, d["names"][4]), ("duplicate blendshape name",)),
        (lambda d: d["frames"][5]["weights"].pop(), ("frame 5: 50 weights, expected 51",)),
        (lambda d: d["frames"][2]["weights"].__setitem__(0, float("nan")), ("NaN/Inf blendshape weights",)),
        (lambda d: d["frames"][2]["weights"].__setitem__(0, "x"), ("frame 2: weights are not all numbers",)),
        (lambda d: d.pop("names"), ("'names' and 'frames'",)),
        (lambda d: d.__setitem__("frames", []), ("'frames' is empty",)),
    ],
)
def test_beat_bad_json(beat_copy, edit, fragments):
    path = beat_copy / "2" / "2_scott_0_65_65.json"
    _edit_json(path, edit)
    reader = get_reader("beat")(beat_copy)
    with pytest.raises(FormatError) as info:
        reader.load(next(it for it in reader.items() if it.name == path.stem))
    one_line_error(info, path, *fragments)


def test_beat_truncated_json(beat_copy):
    path = beat_copy / "2" / "2_scott_0_65_65.json"
    path.write_text(path.read_text()[:500])
    reader = get_reader("beat")(beat_copy)
    with pytest.raises(FormatError) as info:
        reader.load(next(it for it in reader.items() if it.name == path.stem))
    one_line_error(info, path, "not valid JSON")


def test_beat_missing_and_unreadable_wav(beat_copy):
    reader = get_reader("beat")(beat_copy)
    items = {it.name: it for it in reader.items()}
    missing = beat_copy / "2" / "2_scott_0_65_65.wav"
    missing.unlink()
    with pytest.raises(FormatError) as info:
        reader.load(items["2_scott_0_65_65"])
    one_line_error(info, missing, "audio file not found")
    broken = beat_copy / "2" / "2_scott_0_72_72.wav"
    broken.write_bytes(b"RIFF\x00\x00\x00\x00garbage")
    with pytest.raises(FormatError) as info:
        reader.load(items["2_scott_0_72_72"])
    one_line_error(info, broken, "unreadable audio")


def test_beat_irregular_time_is_flagged(beat_copy):
    path = beat_copy / "1" / "1_wayne_0_72_72.json"

    def shift(d):
        for frame in d["frames"][60:]:
            frame["time"] += 0.05

    _edit_json(path, shift)
    reader = get_reader("beat")(beat_copy)
    with pytest.warns(FdtoolsDataWarning, match="deviates"):
        seq = reader.load(next(it for it in reader.items() if it.name == path.stem))
    assert seq.notes["time_irregular"] is True and seq.notes["time_max_deviation_s"] == pytest.approx(0.05, abs=1e-4)
    assert seq.frames.shape[0] == 120  # never decimated or resampled
    assert seq.timestamps[60] == pytest.approx(1.05, abs=1e-6)


def test_beat_annotations_beside_and_in_sibling_tree(beat_copy):
    reader = get_reader("beat")(beat_copy)
    items = {it.name: it for it in reader.items()}
    seq = reader.load(items["1_wayne_0_73_73"])
    assert seq.labels["emotion_segments"][0] == {"label": "anger", "start": 0.0, "end": 1.0, "duration": 1.0, "score": 1.0}
    assert all(set(s) == {"label", "start", "end", "duration", "score", "keywords"} for s in seq.labels["semantic_segments"])
    assert seq.labels["textgrid"] == "1/1_wayne_0_73_73.TextGrid"
    assert seq.labels["words"] and all(w[0] < w[1] and w[2] for w in seq.labels["words"])
    # v0.2.0 layout: annotations in beat_annotations_english/<speaker>/ beside the root
    sibling = beat_copy.parent / "beat_annotations_english" / "1"
    sibling.mkdir(parents=True)
    for suffix in (".csv", ".txt", ".TextGrid"):
        shutil.move(beat_copy / "1" / f"1_wayne_0_73_73{suffix}", sibling / f"1_wayne_0_73_73{suffix}")
    (sibling / "1_wayne_0_73_73.csv").write_text("happiness,0,0.5,0.5,1\n")
    item = next(it for it in reader.items() if it.name == "1_wayne_0_73_73")
    seq = reader.load(item)
    assert seq.labels["emotion_segments"] == [{"label": "happiness", "start": 0.0, "end": 0.5, "duration": 0.5, "score": 1.0}]
    assert seq.labels["textgrid"] == "../beat_annotations_english/1/1_wayne_0_73_73.TextGrid"
    (sibling / "1_wayne_0_73_73.csv").write_text("happiness,0,oops,0.5,1\n")
    with pytest.raises(FormatError) as info:
        reader.load(item)
    one_line_error(info, sibling / "1_wayne_0_73_73.csv", "line 1: 'oops' is not a number")


def test_textgrid_short_format(tmp_path):
    path = tmp_path / "a.TextGrid"
    path.write_text('File type = "ooTextFile"\nObject class = "TextGrid"\n\n0\n1.5\n<exists>\n2\n"IntervalTier"\n"words"\n0\n1.5\n2\n'
                    '0\n0.7\n"hello"\n0.7\n1.5\n"say ""hi"""\n"TextTier"\n"marks"\n0\n1.5\n1\n0.3\n"m"\n')  # fmt: skip
    assert read_textgrid_tiers(path) == {"words": [[0.0, 0.7, "hello"], [0.7, 1.5, 'say "hi"']]}
    (tmp_path / "b.TextGrid").write_text("not a textgrid")
    with pytest.raises(FormatError, match="malformed TextGrid"):
        read_textgrid_tiers(tmp_path / "b.TextGrid")


def test_beat_reader_is_picklable(beat_tree):
    reader = get_reader("beat")(beat_tree)
    reader.describe()
    item = reader.items()[0]
    clone = pickle.loads(pickle.dumps(reader))
    np.testing.assert_array_equal(clone.load(item).frames, reader.load(item).frames)


# ---- Maya / UUDaMM -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def maya_tree(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("maya") / "uudamm"
    synth_maya.write(root, subjects=2, sentences=2, seconds=2.0, vertices=None, seed=1)
    return root


@pytest.fixture
def maya_copy(maya_tree, tmp_path) -> Path:
    return Path(shutil.copytree(maya_tree, tmp_path / "uudamm"))


def _read_values(path: Path) -> np.ndarray:
    lines = [line for line in path.read_text().splitlines() if line and line != "#EOF"]
    return np.array([[float(v) for v in line.split(",")] for line in lines], dtype=np.float32)


def test_maya_describe_items_and_decoys(maya_tree):
    reader = get_reader("maya")(maya_tree)
    desc = reader.describe()
    assert desc.kind == "rig" and desc.fps == 30.0 and desc.units == "rig units"
    assert desc.channel_names == synthetic_ray_rig().channel_names
    assert desc.extra["rig_namespace"] == "Synthetic_Ray_2000_01_01"
    assert desc.extra["skipped_file_counts"] == {"60fps": 2, "not_v2": 2}
    assert len(desc.channel_groups["mouth"]) + len(desc.channel_groups["upper_face"]) == 192
    items = reader.items()
    assert [it.name for it in items] == ["actor1_2019-01-01_S1_T1", "actor1_2019-01-01_S1_T2",
                                         "actor2_2019-01-02_S1_T1", "actor2_2019-01-02_S1_T2"]  # fmt: skip
    assert {it.subject for it in items} == {"actor1", "actor2"}
    assert all("60fps" not in p and "-v2" in p for it in items for p in it.paths)
    assert [len(it.paths) for it in items] == [2, 3, 2, 3]


def test_maya_load_concatenates_files_in_frame_order(maya_tree):
    reader = get_reader("maya")(maya_tree)
    item = reader.items()[1]  # three files
    seq = reader.load(item)
    expected = np.concatenate([_read_values(maya_tree / p) for p in item.paths])
    assert seq.frames.shape == (60, 192) and seq.frames.dtype == np.float32
    np.testing.assert_array_equal(seq.frames, expected)
    np.testing.assert_allclose(seq.timestamps, np.arange(60) / 30.0)
    assert "gaps" not in seq.notes and "overlaps" not in seq.notes and seq.notes["frame_ids_first"] == 0
    assert seq.audio_source_rate == 48000 and seq.audio.shape == (32000,)
    assert seq.labels == {"actor": 1, "date": "2019-01-01", "session": 1, "take": 2, "files": 3}
    assert seq.audio_file == "2019-01-01/Session1/Take2/head_1/head_1.wav"


def _take_folder(root: Path) -> Path:
    folder = root / "2020-05-05" / "Session2" / "Take7" / "head_3"
    folder.mkdir(parents=True)
    return folder


def _write_rows(path: Path, frame_ids, width: int = 192, eof: bool = True) -> None:
    rows = [",".join([str(float(i))] + ["0.5"] * (width - 1)) for i in frame_ids]
    path.write_text("\n".join(rows + (["#EOF"] if eof else [])) + "\n")


def test_maya_sorts_by_start_frame_not_by_name(maya_copy):
    folder = _take_folder(maya_copy)
    for start in (0, 5, 10, 100):  # "head_3_100-..." and "head_3_10-..." sort before "head_3_5-..." as text
        _write_rows(folder / f"head_3_{start}-{start + 4}-v2.csv", range(start, start + 5))
    reader = get_reader("maya")(maya_copy)
    item = next(it for it in reader.items() if it.name == "actor3_2020-05-05_S2_T7")
    with pytest.raises(FormatError, match="85 frame.s. missing inside the sequence"):  # never concatenated across the gap
        reader.load(item)
    seq = get_reader("maya")(maya_copy, fill_gaps=True).load(item)
    real = seq.valid
    assert seq.frames[real, 0].tolist() == [float(i) for i in [*range(15), *range(100, 105)]]
    assert len(seq.frames) == 105 and int((~real).sum()) == 85 and seq.notes["interpolated_frames"] == 85
    assert seq.notes["gaps"] == [{"after_frame": 14, "missing": 85}]
    assert seq.timestamps[100] == pytest.approx(100 / 30.0)
    assert seq.audio is None and seq.audio_source_rate is None


def test_maya_overlap_keeps_frames_once(maya_copy):
    folder = _take_folder(maya_copy)
    _write_rows(folder / "head_3_0-9-v2.csv", range(10))
    _write_rows(folder / "head_3_8-14-v2.csv", range(8, 15))
    reader = get_reader("maya")(maya_copy)
    seq = reader.load(next(it for it in reader.items() if it.name.startswith("actor3")))
    assert seq.frames[:, 0].tolist() == [float(i) for i in range(15)]
    assert seq.notes["overlaps"] == [{"file": "2020-05-05/Session2/Take7/head_3/head_3_8-14-v2.csv", "frames_dropped": 2}]


@pytest.mark.parametrize(
    "content, fragments",
    [
        ("1.0,2.0\n#EOF\n", ("line 1: 2 values, expected 192",)),
        (",".join(["0"] * 192) + "\n" + ",".join(["0"] * 191) + "\n#EOF\n", ("line 2: 191 values, expected 192",)),
        (",".join(["0"] * 191 + ["abc"]) + "\n#EOF\n", ("line 1: 'abc' is not a number",)),
        (",".join(["0"] * 191 + ["nan"]) + "\n#EOF\n", ("NaN/Inf rig values",)),
        (",".join(["0"] * 192) + "\n#EOF\n" + ",".join(["0"] * 192) + "\n", ("line 3: content after #EOF",)),
        ("#EOF\n", ("no data rows",)),
    ],
)
def test_maya_bad_csv(maya_copy, content, fragments):
    path = _take_folder(maya_copy) / "head_3_0-0-v2.csv"
    path.write_text(content)
    reader = get_reader("maya")(maya_copy)
    with pytest.raises(FormatError) as info:
        reader.load(next(it for it in reader.items() if it.name.startswith("actor3")))
    one_line_error(info, path, *fragments)


def test_maya_missing_eof_is_recorded(maya_copy):
    folder = _take_folder(maya_copy)
    _write_rows(folder / "head_3_0-4-v2.csv", range(5), eof=False)
    reader = get_reader("maya")(maya_copy)
    with pytest.warns(FdtoolsDataWarning, match="no #EOF"):
        seq = reader.load(next(it for it in reader.items() if it.name.startswith("actor3")))
    assert seq.notes["eof_missing"] == ["2020-05-05/Session2/Take7/head_3/head_3_0-4-v2.csv"]


def test_maya_generic_names_without_control_lists(maya_copy):
    (maya_copy / "RayControls.txt").unlink()
    (maya_copy / "RayControls2.txt").unlink()
    with pytest.warns(FdtoolsDataWarning, match="ch000..ch191"):
        desc = get_reader("maya")(maya_copy).describe()
    assert desc.channel_names[0] == "ch000" and desc.channel_names[-1] == "ch191"
    assert desc.extra["channel_names_source"] == "generic" and desc.extra["warnings"]
    assert desc.channel_groups == {}


def test_maya_control_list_options(maya_copy, tmp_path):
    rig_dir = shared_data() / "rig"
    if not (rig_dir / "RayControls.txt").is_file():
        pytest.skip("shared data (rig/RayControls*.txt) not available")
    reader = get_reader("maya")(maya_copy, controls=rig_dir / "RayControls.txt", attributes=rig_dir / "RayControls2.txt")
    desc = reader.describe()
    assert desc.channel_names[0] == "ray_ac_lf_eyesocket_in.translateX" and len(desc.channel_names) == 192
    assert desc.extra["rig_namespace"] == "CGTarian_Ray_2018_10_02" and desc.extra["n_controls"] == 88
    assert reader.load(reader.items()[0]).frames.shape[1] == 192


def test_maya_control_options_need_both(maya_tree):
    with pytest.raises(ValueError, match="both"):
        get_reader("maya")(maya_tree, controls=maya_tree / "RayControls.txt")


def test_maya_headered_csv_is_remapped_by_name(tmp_path):
    root = tmp_path / "headered"
    folder = _take_folder(root)
    names = ["jaw.rotateX", "lip.translateY", "brow.translateY"]
    (folder / "head_3_0-2-v2.csv").write_text("jaw.rotateX,lip.translateY,brow.translateY\n1,2,3\n4,5,6\n7,8,9\n#EOF\n")
    (folder / "head_3_3-4-v2.csv").write_text("ns:brow.translateY,ns:jaw.rotateX,ns:lip.translateY\n30,10,20\n60,40,50\n#EOF\n")
    reader = get_reader("maya")(root)
    desc = reader.describe()
    assert desc.channel_names == names and desc.channel_groups["mouth"] == ["jaw.rotateX", "lip.translateY"]
    seq = reader.load(reader.items()[0])
    assert seq.frames.tolist() == [[1, 2, 3], [4, 5, 6], [7, 8, 9], [10, 20, 30], [40, 50, 60]]
    (folder / "head_3_3-4-v2.csv").write_text("jaw.rotateX,lip.translateY,nose.translateY\n1,2,3\n#EOF\n")
    with pytest.raises(FormatError) as info:
        reader.load(reader.items()[0])
    one_line_error(info, folder / "head_3_3-4-v2.csv", "missing ['brow.translateY']", "unknown ['nose.translateY']")


def test_maya_reader_is_picklable(maya_tree):
    reader = get_reader("maya")(maya_tree)
    reader.describe()
    clone = pickle.loads(pickle.dumps(reader))
    item = reader.items()[0]
    np.testing.assert_array_equal(clone.load(item).frames, reader.load(item).frames)


# ---- Live Link Face ----------------------------------------------------------------------------


def test_parse_timecode():
    assert parse_timecode("12:27:47:47.169", 60.0) == pytest.approx(12 * 3600 + 27 * 60 + 47 + 47.169 / 60)
    assert parse_timecode("00:00:01:02.000", 60.0) == pytest.approx(1 + 2 / 60)
    assert parse_timecode("00:00:00:15", 30.0) == pytest.approx(0.5)
    with pytest.raises(ValueError):
        parse_timecode("12:27:47", 60.0)


def test_real_live_link_capture():
    path = shared_data() / "livelinkface" / "S07-001.csv"
    if not path.is_file():
        pytest.skip("shared data (livelinkface/S07-001.csv) not available")
    reader = get_reader("livelink")(path.parent)
    desc = reader.describe()
    assert desc.fps == 30.0 and desc.channel_names == list(ARKIT_52) + list(HEAD_EYE_ROTATIONS)
    assert desc.channel_groups["head_eye_rotation"] == list(HEAD_EYE_ROTATIONS)
    [item] = reader.items()
    assert item.name == "S07-001"
    seq = reader.load(item)
    # 2028 rows; the timecodes skip two frames, which are filled (not compacted) and marked invalid
    assert seq.frames.shape == (2030, 61) and seq.fps == 30.0
    assert seq.notes["dropped_rows"] == 2 and int((~seq.valid).sum()) == 2
    assert seq.timestamps[0] == 0.0 and seq.timestamps[-1] == pytest.approx(67.624, abs=0.01)
    assert seq.notes["timecode_start"] == "12:27:47:47.169"
    assert seq.audio is None
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header, first, last = rows[0], rows[1], rows[-1]
    for name in ("JawLeft", "JawRight", "MouthLeft", "MouthRight", "EyeBlinkLeft", "TongueOut"):
        canonical = name[0].lower() + name[1:]
        assert seq.frames[0, desc.channel_names.index(canonical)] == pytest.approx(float(first[header.index(name)]))
    assert seq.frames[-1, desc.channel_names.index("rightEyeRoll")] == pytest.approx(float(last[header.index("RightEyeRoll")]))
    assert seq.frames[:, :52].min() >= 0.0 and seq.frames[:, :52].max() <= 1.0


@pytest.fixture(scope="module")
def llf_tree(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("llf") / "takes"
    synth_livelink.write(root, subjects=1, sentences=2, seconds=2.0, vertices=None, seed=5)
    return root


def test_live_link_synthetic_take(llf_tree):
    reader = get_reader("livelink")(llf_tree)
    desc = reader.describe()
    assert desc.fps == 30.0 and len(desc.channel_names) == 61 and desc.extra["dropped_channels"] == []
    items = reader.items()
    assert [it.name for it in items] == ["S01-001", "S01-002"] and items[0].subject == "performer1"
    seq = reader.load(items[0])
    assert seq.frames.shape == (60, 61) and seq.fps == 30.0
    np.testing.assert_allclose(seq.timestamps, np.arange(60) / 30.0, atol=2e-4)
    assert seq.audio_source_rate == 16000 and seq.audio.shape == (32000,)
    with open(llf_tree / items[0].paths[0], newline="") as fh:
        rows = list(csv.reader(fh))
    column = rows[0].index("MouthLeft")
    assert rows[0].index("MouthRight") < column  # LLF order
    np.testing.assert_allclose(seq.frames[:, ARKIT_52.index("mouthLeft")], [float(r[column]) for r in rows[1:]], atol=1e-7)


def test_live_link_options(llf_tree):
    reader = get_reader("livelink")(llf_tree, rotations="drop", fps=60.0, subject="anna")
    assert reader.describe().channel_names == list(ARKIT_52)
    item = reader.items()[0]
    seq = reader.load(item)
    assert item.subject == "anna" and seq.frames.shape == (60, 52) and seq.fps == 60.0
    assert seq.notes["fps_from_timecode"] == 30.0 and seq.notes["timecode_irregular"] is True


@pytest.mark.parametrize("variant, n_channels", [("blendshapecount", 61), ("facediffuser51", 51)])
def test_live_link_variants(tmp_path, variant, n_channels):
    synth_livelink.write(tmp_path, subjects=1, sentences=1, seconds=2.0, vertices=None, seed=0, variant=variant)
    reader = get_reader("livelink")(tmp_path)
    desc = reader.describe()
    assert len(desc.channel_names) == n_channels and desc.fps == 30.0
    seq = reader.load(reader.items()[0])
    assert seq.frames.shape == (60, n_channels)
    if variant == "facediffuser51":
        assert desc.channel_names == list(ARKIT_51)
        assert seq.timestamps[1] == pytest.approx(1 / 30.0)


def test_live_link_mixed_tree_keeps_common_channels(tmp_path):
    synth_livelink.write(tmp_path / "a", subjects=1, sentences=1, seconds=2.0, vertices=None, seed=0)
    synth_livelink.write(tmp_path / "b", subjects=1, sentences=1, seconds=2.0, vertices=None, seed=1, variant="facediffuser51")
    # by default a take lacking channels other takes have is an error, never a silent drop from every take
    strict = get_reader("livelink")(tmp_path)
    assert len(strict.describe().channel_names) == 61
    with pytest.raises(FormatError, match="lacks channel"):
        strict.load(strict.items()[1])
    reader = get_reader("livelink")(tmp_path, missing_channels="drop")
    desc = reader.describe()
    assert desc.channel_names == list(ARKIT_51)
    assert desc.extra["dropped_channels"] == ["tongueOut", *HEAD_EYE_ROTATIONS]
    assert [it.name for it in reader.items()] == ["a_performer1_S01-001", "b_performer1_S01-001"]
    assert reader.load(reader.items()[1]).frames.shape == (60, 51)


def _llf_file(tmp_path: Path, header: list[str], rows: list[list[str]]) -> Path:
    path = tmp_path / "take" / "T-001.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(",".join(r) for r in [header, *rows]) + "\n")
    return path


def _good_row(k: int, n: int) -> list[str]:
    return [f"10:00:00:{2 * k:02d}.000", str(n)] + ["0.1000000000"] * n


@pytest.mark.parametrize(
    "mutate, fragments",
    [
        (lambda h, r: r[1].pop(), ("line 3: 53 columns, expected 54",)),
        (lambda h, r: r[2].__setitem__(5, "nope"), ("line 4: 'nope' is not a number",)),
        (lambda h, r: r[2].__setitem__(5, "nan"), ("NaN/Inf channel values",)),
        (lambda h, r: r[0].__setitem__(0, "10:00"), ("line 2: timecode '10:00' is not HH:MM:SS:FF.mmm",)),
        (lambda h, r: h.__setitem__(4, "MouthOpen"), ("unknown column name(s) ['MouthOpen']",)),
        (lambda h, r: h.__setitem__(4, "EyeBlinkLeft"), ("column 'EyeBlinkLeft' repeats 'EyeBlinkLeft'",)),
    ],
)
def test_live_link_bad_csv(tmp_path, mutate, fragments):
    header = ["timecode", "BlendshapeCount", *LLF_52]
    rows = [_good_row(k, 52) for k in range(4)]
    mutate(header, rows)
    path = _llf_file(tmp_path, header, rows)
    with pytest.raises(FormatError) as info:
        reader = get_reader("livelink")(tmp_path)
        reader.load(reader.items()[0])
    one_line_error(info, path, *fragments)


def test_live_link_lowercase_header_and_no_rotations(tmp_path):
    header = ["TIMECODE", "blendshapecount", *[n.lower() for n in LLF_52]]
    _llf_file(tmp_path, header, [_good_row(k, 52) for k in range(6)])
    reader = get_reader("livelink")(tmp_path)
    assert reader.describe().channel_names == list(ARKIT_52)
    seq = reader.load(reader.items()[0])
    assert seq.frames.shape == (6, 52) and seq.fps == 30.0


def test_live_link_unreadable_wav(tmp_path):
    path = _llf_file(tmp_path, ["Timecode", "BlendShapeCount", *LLF_52], [_good_row(k, 52) for k in range(3)])
    path.with_suffix(".wav").write_bytes(b"not audio at all")
    reader = get_reader("livelink")(tmp_path)
    with pytest.raises(FormatError) as info:
        reader.load(reader.items()[0])
    one_line_error(info, path.with_suffix(".wav"), "unreadable audio")
