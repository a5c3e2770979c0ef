"""Live Link Face CSV export: blendshape columns clamped to [0, 1] (and counted), rotations untouched,
and a real capture's own spelling of the BlendShapeCount column kept through ingest and export."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from fdtools import open_store
from fdtools.cli import app
from fdtools.export import export_dataset
from fdtools.formats.base import SourceSequence
from fdtools.ingest import ingest
from fdtools.retarget import load_map
from fdtools.retarget.apply import apply_map
from fdtools.rigs.arkit import LLF_VALUE_COLUMNS
from fdtools.store import DatasetWriter
from tests.store_factory import rig_description

CHANNELS = ("jawOpen", "eyeBlinkLeft", "headYaw")


def overshooting_store(path):
    """jawOpen overshoots both ends (2 below 0, 1 above 1), headYaw (a rotation) goes past -1 and 1."""
    frames = np.array([[-0.2, 0.5, -1.4], [0.3, 1.0, 0.2], [1.3, 0.0, 1.6], [-0.01, 0.7, 0.0]], np.float32)
    desc = rig_description(CHANNELS)
    with DatasetWriter(path, "pred", desc, provenance={"command": "test"}) as writer:
        writer.add(SourceSequence(name="take", subject="s", frames=frames, fps=desc.fps, source_file="", source_sha256=""))
    return frames


def columns(csv_path) -> dict[str, np.ndarray]:
    lines = csv_path.read_text().splitlines()
    header = lines[0].split(",")
    rows = np.array([[float(v) for v in line.split(",")[2:]] for line in lines[1:]])
    return {name: rows[:, i - 2] for i, name in enumerate(header) if i >= 2}


def test_blendshapes_are_clamped_and_counted_rotations_keep_their_range(tmp_path):
    frames = overshooting_store(tmp_path / "s.zarr")
    result = CliRunner().invoke(app, ["export", str(tmp_path / "s.zarr"), "--format", "livelink", "--out", str(tmp_path / "out"), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["clamped"] == {"below": 2, "above": 1} and report["sequences"][0]["clamped"] == {"below": 2, "above": 1}
    assert "blendshape values clamped to [0, 1]: 2 below 0, 1 above 1" in report["notes"]
    got = columns(tmp_path / "out" / "take.csv")
    np.testing.assert_allclose(got["JawOpen"], np.clip(frames[:, 0], 0, 1), atol=1e-7)
    np.testing.assert_allclose(got["EyeBlinkLeft"], frames[:, 1], atol=1e-7)
    np.testing.assert_allclose(got["HeadYaw"], frames[:, 2], atol=1e-7)  # not clamped
    text = CliRunner().invoke(app, ["export", str(tmp_path / "s.zarr"), "--format", "livelink", "--out", str(tmp_path / "text")])
    assert "2 below 0, 1 above 1" in text.output

    report = export_dataset(open_store(tmp_path / "s.zarr")["pred"], "livelink", tmp_path / "raw", options={"clamp": False})
    assert "clamped" not in report and "clamped" not in report["sequences"][0]
    np.testing.assert_allclose(columns(tmp_path / "raw" / "take.csv")["JawOpen"], frames[:, 0], atol=1e-7)


def test_a_capture_keeps_its_blendshapecount_spelling_through_ingest_and_export(tmp_path, shared_data):
    capture = shared_data / "livelinkface" / "S07-001.csv"
    text = capture.read_text()
    assert text.startswith("Timecode,BlendShapeCount,")
    for spelling in ("BlendshapeCount",):  # BlendShapeCount (the capture's own): tests/test_retarget.py
        src = tmp_path / spelling / "take"
        src.mkdir(parents=True)
        (src / capture.name).write_text(text.replace("BlendShapeCount", spelling, 1))
        ingest("livelink", src, tmp_path / spelling / "a.zarr", name="llf")
        apply_map(tmp_path / spelling / "a.zarr", load_map("arkit52-to-livelink"), tmp_path / spelling / "b.zarr")
        retargeted = open_store(tmp_path / spelling / "b.zarr")["llf"]
        assert retargeted.channel_names == list(LLF_VALUE_COLUMNS)
        report = export_dataset(retargeted, "livelink", tmp_path / spelling / "export")
        assert report["clamped"] == {"below": 0, "above": 0}  # a real capture stays inside [0, 1]
        exported = tmp_path / spelling / "export" / capture.name
        assert exported.read_bytes() == (src / capture.name).read_bytes()  # the header's spelling too
