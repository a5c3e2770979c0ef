"""``validate`` catches every corruption class, and the store CLI commands behave."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import zarr
from typer.testing import CliRunner

from fdtools.cli import app
from fdtools.store.validate import validate_store
from tests.store_factory import rig_description, vertex_description, write_toy


@pytest.fixture
def vertex_store(tmp_path):
    path = tmp_path / "v.zarr"
    write_toy(path, "v", vertex_description(), n=4)
    assert validate_store(path) == []
    return path


@pytest.fixture
def rig_store(tmp_path):
    path = tmp_path / "r.zarr"
    write_toy(path, "r", rig_description(), n=3)
    assert validate_store(path) == []
    return path


def _edit_attrs(node_dir, edit):
    meta = json.loads((node_dir / "zarr.json").read_text())
    edit(meta["attributes"]["fdtools"])
    (node_dir / "zarr.json").write_text(json.dumps(meta))


def _array(path, name):
    return zarr.open_array(str(path / name), mode="r+")


def _problems(path, needle):
    problems = validate_store(path)
    assert any(needle in p for p in problems), problems
    return problems


def test_nan_in_frames(vertex_store):
    frames = _array(vertex_store, "v/frames")
    frames[7, 3] = np.nan
    _problems(vertex_store, "frames: NaN/Inf values (first at row 7)")


def test_inf_in_audio(vertex_store):
    audio = _array(vertex_store, "v/audio")
    audio[100] = np.inf
    _problems(vertex_store, "audio: NaN/Inf")


def test_offsets_not_contiguous(vertex_store):
    off = _array(vertex_store, "v/sequences/frame_offset")
    values = off[:]
    values[2] += 5
    off[:] = values
    _problems(vertex_store, "frame_offset of")


def test_offsets_not_monotone(vertex_store):
    off = _array(vertex_store, "v/sequences/audio_offset")
    values = off[:]
    values[1], values[2] = values[2], values[1]
    off[:] = values
    _problems(vertex_store, "audio_offset is not monotone")


def test_ranges_past_the_array(vertex_store):
    cnt = _array(vertex_store, "v/sequences/frame_count")
    values = cnt[:]
    values[-1] += 10
    cnt[:] = values
    problems = validate_store(vertex_store)
    assert any("frame ranges end at" in p for p in problems), problems


def test_audio_inconsistent_with_frames(vertex_store):
    cnt = _array(vertex_store, "v/sequences/audio_count")
    off = _array(vertex_store, "v/sequences/audio_offset")
    audio = _array(vertex_store, "v/audio")
    values = cnt[:]
    values[-1] -= 16000  # one second of audio missing
    cnt[:] = values
    audio.resize((int(off[-1] + values[-1]),))
    _problems(vertex_store, "audio samples for")


def test_template_shape_and_missing_subject(vertex_store):
    _edit_attrs(vertex_store / "v", lambda a: a.update(template_subjects=["F1"]))
    problems = _problems(vertex_store, "templates: shape")
    assert any("no template for subject F2" in p for p in problems)


def test_region_and_face_indices_out_of_range(vertex_store):
    region = _array(vertex_store, "v/regions/lips")
    region[0] = 40
    faces = _array(vertex_store, "v/faces")
    faces[0, 0] = -1
    problems = _problems(vertex_store, "regions: lips has indices outside")
    assert any("faces: indices outside" in p for p in problems)


def test_schema_violation(vertex_store):
    _edit_attrs(vertex_store / "v", lambda a: a.update(kind="pointcloud", fps=-1))
    problems = validate_store(vertex_store)
    assert any("dataset-v1 schema: kind" in p for p in problems), problems
    assert any("dataset-v1 schema: fps" in p for p in problems), problems


def test_missing_array(vertex_store):
    shutil.rmtree(vertex_store / "v" / "timestamps")
    _problems(vertex_store, "missing timestamps")


def test_listed_but_missing_and_unlisted_group(vertex_store):
    shutil.copytree(vertex_store / "v", vertex_store / "stray")
    _edit_attrs(vertex_store, lambda a: a.update(datasets=["v", "gone"]))
    problems = _problems(vertex_store, "gone: listed in the root metadata but missing")
    assert any("stray: group not listed" in p for p in problems)


def test_split_naming_unknown_sequence(vertex_store):
    _edit_attrs(vertex_store / "v", lambda a: a.update(splits={"x": {"splits": {"train": ["nope"], "test": []}, "counts": {}, "params": {}, "hash": "0", "created": "now", "seed": None}}))
    problems = _problems(vertex_store, "splits: x/train names unknown sequences")
    assert any("x/test is empty" in p for p in problems)


def test_nan_stats(vertex_store):
    mean = _array(vertex_store, "v/stats/mean")
    mean[0] = np.nan
    _problems(vertex_store, "stats/mean: NaN/Inf")


def test_rig_channel_name_count(rig_store):
    _edit_attrs(rig_store / "r", lambda a: a.update(channel_names=["jawOpen", "mouthClose", "eyeBlinkLeft"], channel_groups={"mouth": ["jawOpen", "tongueOut"]}))
    problems = _problems(rig_store, "channel_names: 3 names for 4 channels")
    assert any("mouth names unknown channels ['tongueOut']" in p for p in problems)


def test_every_problem_is_listed_at_once(vertex_store):
    _array(vertex_store, "v/frames")[0, 0] = np.nan
    _array(vertex_store, "v/regions/lips")[0] = 999
    assert len(validate_store(vertex_store)) >= 2


def test_not_a_store(tmp_path):
    (tmp_path / "x").mkdir()
    assert "not a zarr store" in validate_store(tmp_path / "x")[0]


runner = CliRunner()


def test_cli_validate_lists_problems_and_fails(vertex_store):
    ok = runner.invoke(app, ["validate", str(vertex_store)])
    assert ok.exit_code == 0 and "valid" in ok.output
    _array(vertex_store, "v/frames")[1, 1] = np.inf
    bad = runner.invoke(app, ["validate", str(vertex_store), "--json"])
    assert bad.exit_code == 1
    doc = json.loads(bad.output)
    assert doc["valid"] is False and any("NaN/Inf" in p for p in doc["problems"])


def test_cli_info_json(vertex_store, rig_store):
    result = runner.invoke(app, ["info", str(vertex_store), "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.output)
    ds = doc["datasets"][0]
    assert ds["kind"] == "vertex" and ds["sequences"] == 4 and ds["vertices"] == 40 and ds["regions"] == {"lips": 10, "upper_face": 10}
    assert doc["size_bytes"] > 0 and ds["duration_s"] == pytest.approx(ds["frames"] / 25.0)
    text = runner.invoke(app, ["info", str(rig_store)])
    assert text.exit_code == 0 and "jawOpen" in text.output


def test_cli_pack(vertex_store, tmp_path):
    result = runner.invoke(app, ["pack", str(vertex_store), "--out", str(tmp_path / "p.zip")])
    assert result.exit_code == 0, result.output
    assert validate_store(tmp_path / "p.zip") == []


def test_cli_version_and_help():
    assert runner.invoke(app, ["--version"]).output.startswith("fdtools ")
    help_text = runner.invoke(app, ["--help"]).output
    for command in ("info", "validate", "pack", "ingest", "synth"):
        assert command in help_text
