"""``ingest meshseq`` reads back what ``export --format obj|ply`` writes, with no option: prediction
names such as ``test@F1``, their subjects and the fps come from the export's
manifest."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from fdtools import open_store
from fdtools.cli import app
from fdtools.errors import FormatError
from fdtools.export import export_dataset
from fdtools.formats.base import SourceSequence
from fdtools.formats.meshseq import MeshSequenceReader
from fdtools.store import DatasetWriter
from tests.store_factory import vertex_description


@pytest.fixture(scope="module")
def predictions(tmp_path_factory):
    """A vertex store named as sampled predictions are (``<sentence>@<subject condition>``), at 25 fps."""
    path = tmp_path_factory.mktemp("pred") / "pred.zarr"
    desc = vertex_description(n_vertices=12)
    rng = np.random.default_rng(3)
    with DatasetWriter(path, "pred", desc, provenance={"command": "test"}) as writer:
        for name, subject in (("test@F1", "F1"), ("test@F2", "F2"), ("hello@F1", "F1")):
            frames = (desc.templates[subject][None] + rng.normal(scale=0.01, size=(9, 12, 3))).astype(np.float32)
            audio = rng.uniform(-0.1, 0.1, size=int(9 * 16000 / desc.fps)).astype(np.float32)
            writer.add(SourceSequence(name=name, subject=subject, frames=frames.reshape(9, -1), fps=desc.fps, source_file="",
                                      source_sha256="", audio=audio))
    return open_store(path)["pred"]


@pytest.mark.parametrize("fmt", ["obj", "ply"])
def test_exported_predictions_ingest_back_with_no_option(predictions, tmp_path, fmt):
    export_dataset(predictions, fmt, tmp_path / "out")
    assert (tmp_path / "out" / "test@F1").is_dir()  # the default subject pattern (before the last '_') finds no subject in it
    result = CliRunner().invoke(app, ["ingest", "meshseq", str(tmp_path / "out"), "--out", str(tmp_path / "again.zarr"), "--json"])
    assert result.exit_code == 0, result.output
    again = open_store(tmp_path / "again.zarr")["meshseq"]
    assert sorted(again.sequences) == sorted(predictions.sequences) and again.fps == predictions.fps == 25.0
    for name in predictions.sequences:
        a, b = predictions.sequence(name), again.sequence(name)
        assert b.subject == a.subject and b.fps == a.fps and b.n_frames == a.n_frames
        assert np.array_equal(a.frames, b.frames) and np.array_equal(a.template, b.template)


def test_options_still_win_and_a_tampered_manifest_is_refused(predictions, tmp_path):
    export_dataset(predictions, "obj", tmp_path / "out")
    reader = MeshSequenceReader(tmp_path / "out", fps=50.0, subject_pattern=r"^(?P<subject>[a-z]+)")
    assert reader.opts["fps"] == 50.0 and {i.subject for i in reader.items()} == {"test", "hello"}  # given options win
    manifest = tmp_path / "out" / "fdtools-export.json"
    doc = json.loads(manifest.read_text())
    doc["exports"]["obj"]["sequences"][0]["files"][0] = "../elsewhere"
    manifest.write_text(json.dumps(doc))
    with pytest.raises(FormatError, match="is not the one the export writes for it"):
        MeshSequenceReader(tmp_path / "out")
    manifest.unlink()  # without the manifest: fps.txt beside the frames still gives the rate
    assert MeshSequenceReader(tmp_path / "out", subject_pattern=r"@(F\d)$").describe().fps == 25.0
