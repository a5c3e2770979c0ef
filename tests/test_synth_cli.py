"""`fdtools synth`: a small tree by default; --full = the release's size, with a measured estimate first."""

from __future__ import annotations

import json
import re

from typer.testing import CliRunner

from fdtools.cli import app
from fdtools.synth import full_sizes, get_synth
from fdtools.synth.sizing import estimate_tree_bytes, tree_bytes

runner = CliRunner()


def test_default_beat_tree_is_a_quick_sample(tmp_path):
    result = runner.invoke(app, ["synth", "beat", str(tmp_path / "beat"), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["takes"] < 10 and summary["bytes"] == tree_bytes(tmp_path / "beat") < 5_000_000


def test_full_prints_an_estimate_close_to_what_it_writes(tmp_path):
    out = tmp_path / "beat"
    result = runner.invoke(app, ["synth", "beat", str(out), "--full", "--subjects", "2", "--sentences", "3", "--seconds", "3"])
    assert result.exit_code == 0, result.output
    match = re.search(r"estimated size ([\d.]+) (KB|MB)", result.output)
    assert match, result.output
    estimate = float(match.group(1)) * {"KB": 1e3, "MB": 1e6}[match.group(2)]
    assert abs(estimate - tree_bytes(out)) / tree_bytes(out) < 0.1
    assert len(list(out.glob("*/*.json"))) == 6  # two speakers x three takes: explicit sizes beat --full's


def test_estimate_matches_a_written_tree_with_shared_files(tmp_path):
    write, _ = get_synth("maya")  # tree-level control lists and first-take decoys: not per sequence
    sizes = {**full_sizes("maya"), "sentences": 7, "seconds": 1.0}
    estimate = estimate_tree_bytes(write, sizes)
    write(tmp_path / "maya", **sizes)
    assert abs(estimate - tree_bytes(tmp_path / "maya")) / tree_bytes(tmp_path / "maya") < 0.1


def test_full_release_sizes_and_formats_without_one(tmp_path):
    assert full_sizes("beat")["subjects"] == 30 and full_sizes("biwi")["sentences"] == 40
    assert full_sizes("meshseq") is None
    result = runner.invoke(app, ["synth", "meshseq", str(tmp_path / "m"), "--full"])
    assert result.exit_code == 1 and "no" in result.output and not (tmp_path / "m").exists()


def test_full_stops_before_writing_when_the_disk_is_too_small(tmp_path, monkeypatch):
    import shutil
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda _path: usage(100, 90, 10))
    result = runner.invoke(app, ["synth", "beat", str(tmp_path / "beat"), "--full", "--subjects", "1", "--sentences", "2", "--seconds", "1"])
    assert result.exit_code == 1 and "only 10 B is free" in result.output
    assert not (tmp_path / "beat").exists()
