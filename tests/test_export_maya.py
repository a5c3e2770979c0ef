"""Maya export: NTSC and other rates Maya has no unit for are resampled onto a Maya rate (said in the
report), head / eye rotations key rotate attributes of transforms, the ARKit control CSV names its
columns, and bad names are one-line errors before anything is written."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from typer.testing import CliRunner

from fdtools import open_store
from fdtools.cli import app
from fdtools.errors import ConfigError, FdtoolsError
from fdtools.export import export_dataset
from fdtools.export.maya import maya_rate, maya_time_unit
from fdtools.retarget.rigfiles import read_rig_channels
from tests.store_factory import rig_description, write_toy
from tests.test_export import parse_anim

ARKIT = ("jawOpen", "eyeBlinkLeft", "headYaw", "headPitch", "headRoll", "leftEyeYaw", "rightEyePitch")


def store_at(path, fps: float, names=ARKIT):
    write_toy(path, "rig", replace(rig_description(names), fps=fps), n=1)
    ds = open_store(path)["rig"]
    return ds, ds.sequence(ds.sequences[0])


@pytest.mark.parametrize("fps, rate, unit", [(59.94, 60.0, "ntscf"), (60000 / 1001, 60.0, "ntscf"), (29.97, 30.0, "ntsc"),
                                             (23.976, 24.0, "film"), (33.0, 30.0, "ntsc")])
def test_rates_without_a_maya_unit_are_resampled_to_the_nearest_and_said(tmp_path, fps, rate, unit):
    ds, seq = store_at(tmp_path / "s.zarr", fps)
    result = CliRunner().invoke(app, ["export", str(tmp_path / "s.zarr"), "--format", "maya", "--out", str(tmp_path / "out"), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert any(f"{fps:g} fps has no Maya time unit" in n and f"to {rate:g} fps" in n for n in report["notes"])
    n_keys = round(seq.n_frames * rate / fps)
    assert report["sequences"][0]["maya_fps"] == rate and report["sequences"][0]["maya_keys"] == n_keys
    header, curves = parse_anim(tmp_path / "out" / f"{seq.name}.anim")
    assert header["timeUnit"] == unit and header["endTime"] == str(n_keys)
    jaw = np.array([v for _, v in curves[("blendShape1", "jawOpen")]])
    assert len(jaw) == n_keys and jaw[0] == pytest.approx(seq.frames[0, 0], abs=1e-6)
    k = n_keys // 2  # key k sits at k / rate seconds: between stored frames floor and ceil of k * fps / rate
    position = k * fps / rate
    lo = int(math.floor(position))
    expect = seq.frames[lo, 0] + (position - lo) * (seq.frames[min(lo + 1, seq.n_frames - 1), 0] - seq.frames[lo, 0])
    assert jaw[k] == pytest.approx(expect, abs=1e-6)


def test_maya_rates_key_every_frame_as_stored(tmp_path):
    ds, seq = store_at(tmp_path / "s.zarr", 30.0)
    report = export_dataset(ds, "maya", tmp_path / "out")
    assert report["notes"] == [] and "maya_fps" not in report["sequences"][0]
    header, curves = parse_anim(tmp_path / "out" / f"{seq.name}.anim")
    assert header["timeUnit"] == "ntsc" and len(curves[("blendShape1", "jawOpen")]) == seq.n_frames
    assert maya_time_unit(120) == "120fps" and maya_rate(24) == 24.0
    with pytest.raises(ConfigError, match="no time unit for 59.94 fps"):
        maya_time_unit(59.94)


def test_head_and_eye_rotations_key_rotate_attributes_of_transforms(tmp_path):
    ds, seq = store_at(tmp_path / "s.zarr", 60.0)
    export_dataset(ds, "maya", tmp_path / "out")
    text = (tmp_path / "out" / f"{seq.name}.anim").read_text()
    _, curves = parse_anim(tmp_path / "out" / f"{seq.name}.anim")
    assert list(curves) == [("blendShape1", "jawOpen"), ("blendShape1", "eyeBlinkLeft"), ("head", "rotate.rotateY"),
                            ("head", "rotate.rotateX"), ("head", "rotate.rotateZ"), ("leftEye", "rotate.rotateY"),
                            ("rightEye", "rotate.rotateX")]
    assert "anim rotate.rotateY rotateY head 0 0 0;" in text and "anim rotate.rotateZ rotateZ head 0 0 2;" in text
    blocks = text.split("anim ")[1:]
    assert all(("output angular;" in b) == b.startswith("rotate.") for b in blocks)
    yaw = np.array([v for _, v in curves[("head", "rotate.rotateY")]])
    np.testing.assert_allclose(yaw, np.degrees(seq.frames[:, ARKIT.index("headYaw")]), rtol=1e-7, atol=1e-6)


def test_arkit_control_csv_carries_its_channel_names(tmp_path):
    ds, seq = store_at(tmp_path / "s.zarr", 60.0)
    report = export_dataset(ds, "maya-csv", tmp_path / "out")
    assert "channels.txt" in report["sequences"][0]["files"]
    assert read_rig_channels(tmp_path / "out" / "channels.txt").names == ARKIT
    rows = (tmp_path / "out" / f"{seq.name}.csv").read_text().splitlines()
    assert len(rows[0].split(",")) == len(ARKIT) and rows[-1] == "#EOF"


def test_names_maya_cannot_hold_are_one_line_errors_before_writing(tmp_path):
    store_at(tmp_path / "s.zarr", 60.0, names=("jawOpen", "mouth smile"))
    result = CliRunner().invoke(app, ["export", str(tmp_path / "s.zarr"), "--format", "maya", "--out", str(tmp_path / "out")])
    assert result.exit_code != 0 and isinstance(result.exception, FdtoolsError)
    assert "'mouth smile' is not a Maya name" in str(result.exception) and "\n" not in str(result.exception)
    assert not (tmp_path / "out").exists()
    ds, _ = store_at(tmp_path / "ok.zarr", 60.0)
    with pytest.raises(ConfigError, match="--maya-node 'blend shape' is not a Maya name"):
        export_dataset(ds, "maya", tmp_path / "x", options={"maya_node": "blend shape"})
