"""Parallel ingest behaves like serial ingest: errors name their file, --skip-bad skips, no orphans."""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from fdtools.cli import app
from fdtools.errors import FormatError, ValidationError
from fdtools.ingest import ingest

runner = CliRunner()
REPO = Path(__file__).resolve().parents[1]


def _beat_tree(tmp_path: Path, sentences: int = 3) -> Path:
    src = tmp_path / "beat_src"
    result = runner.invoke(app, ["synth", "beat", str(src), "--subjects", "1", "--sentences", str(sentences), "--seconds", "1"])
    assert result.exit_code == 0, result.output
    return src


def test_errors_survive_pickling():
    err = pickle.loads(pickle.dumps(FormatError("a/b.json", "bad weights")))
    assert isinstance(err, FormatError) and err.path == "a/b.json" and err.problem == "bad weights"
    verr = pickle.loads(pickle.dumps(ValidationError("s.zarr", ["x", "y"])))
    assert verr.problems == ["x", "y"]


@pytest.mark.parametrize("workers", [1, 2])
def test_bad_file_is_named_and_skip_bad_skips(tmp_path, workers):
    src = _beat_tree(tmp_path)
    bad = sorted(src.rglob("*.json"))[1]
    bad.write_text('{"names": ["jawOpen"], "frames": [[1.0, ')  # torn JSON
    store = tmp_path / "s.zarr"
    with pytest.raises(FormatError) as info:
        ingest("beat", src, store, workers=workers)
    assert bad.name in str(info.value)
    result = runner.invoke(app, ["ingest", "beat", str(src), "--out", str(store), "--workers", str(workers), "--skip-bad", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout[result.stdout.index("{"):])
    assert report["n_sequences"] == 2 and [s["name"] for s in report["skipped"]] == [bad.stem]
    assert bad.name in report["skipped"][0]["source"]


def test_parallel_error_exits_with_one_line_naming_the_file(tmp_path):
    src = _beat_tree(tmp_path)
    bad = sorted(src.rglob("*.json"))[0]
    bad.write_bytes(b"")
    proc = subprocess.run([sys.executable, "-c", "from fdtools.cli import main; main()", "ingest", "beat", str(src), "--out", str(tmp_path / "s.zarr"), "--workers", "2"],
                          capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(REPO)}, timeout=120)
    assert proc.returncode == 1
    assert bad.name in proc.stderr and "Traceback" not in proc.stderr and "BrokenProcessPool" not in proc.stderr


def _descendants(pid: int) -> list[int]:
    psutil = pytest.importorskip("psutil")
    return [p.pid for p in psutil.Process(pid).children(recursive=True)]


def test_killing_the_parent_leaves_no_orphan_workers(tmp_path):
    psutil = pytest.importorskip("psutil")
    src = _beat_tree(tmp_path, sentences=6)
    script = textwrap.dedent(f"""
        import fdtools.formats as formats
        formats._READERS["slowbeat"] = "tests.slow_reader:SlowBeatReader"
        from fdtools.ingest import ingest
        ingest("slowbeat", {str(src)!r}, {str(tmp_path / 's.zarr')!r}, workers=2)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], env={**os.environ, "PYTHONPATH": str(REPO)}, cwd=REPO)
    try:
        children: list[int] = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(children) < 3:  # forkserver + 2 workers
            time.sleep(0.2)
            children = _descendants(proc.pid)
        assert len(children) >= 3, "workers never started"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 15
        alive = children
        while time.monotonic() < deadline and alive:
            time.sleep(0.2)
            alive = [c for c in children if psutil.pid_exists(c) and psutil.Process(c).status() != psutil.STATUS_ZOMBIE]
        assert not alive, f"orphan workers still running: {alive}"
    finally:
        if proc.poll() is None:
            proc.kill()
