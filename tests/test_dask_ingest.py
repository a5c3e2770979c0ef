"""``--executor dask``: the same bytes as the serial path and the process pool, worker loss, resume, bad files.

One two-worker ``LocalCluster`` (single-threaded worker processes) serves the module. Chunks are
shrunk in this process (where the writer lays out the partial dataset) so every sequence spans
several chunks: workers then write whole chunks themselves and this process the shared ones.
"""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest
from typer.testing import CliRunner

from fdtools.cli import app
from fdtools.errors import FormatError
from fdtools.ingest import ingest
from fdtools.store import layout as L
from fdtools.store.validate import validate_store
from fdtools.store.writer import partial_path

distributed = pytest.importorskip("distributed")

runner = CliRunner()
FRAME_CHUNK_ROWS, AUDIO_CHUNK = 32, 5000  # a 2 s take at 60 fps: ~4 frame chunks, ~6 audio chunks
TIMEOUT_S = 120


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=50) as local:
        yield local


@pytest.fixture(autouse=True)
def small_chunks(monkeypatch):
    monkeypatch.setattr(L, "frame_chunk_rows", lambda n_channels: FRAME_CHUNK_ROWS)
    monkeypatch.setattr(L, "AUDIO_CHUNK_SAMPLES", AUDIO_CHUNK)


@pytest.fixture(scope="module")
def beat_tree(tmp_path_factory) -> Path:
    src = tmp_path_factory.mktemp("dask") / "beat_src"
    result = runner.invoke(app, ["synth", "beat", str(src), "--subjects", "2", "--sentences", "3", "--seconds", "2"])
    assert result.exit_code == 0, result.output
    return src


def _without_times(value):
    """JSON metadata minus what differs between any two runs (creation times, the command line)."""
    if isinstance(value, dict):
        return {k: _without_times(v) for k, v in value.items() if k not in ("created", "updated", "command")}
    if isinstance(value, list):
        return [_without_times(v) for v in value]
    return value


def store_contents(store: Path) -> dict[str, object]:
    """Every file of a store: bytes, or parsed metadata without timestamps."""
    out: dict[str, object] = {}
    for path in sorted(p for p in store.rglob("*") if p.is_file()):
        rel = path.relative_to(store).as_posix()
        out[rel] = _without_times(json.loads(path.read_text())) if path.name == "zarr.json" else path.read_bytes()
    return out


def test_serial_process_pool_and_dask_write_identical_bytes(beat_tree, cluster, tmp_path):
    serial, pool, on_dask = tmp_path / "serial.zarr", tmp_path / "pool.zarr", tmp_path / "dask.zarr"
    ingest("beat", beat_tree, serial, executor="local")
    ingest("beat", beat_tree, pool, executor="processes", workers=2)
    report = ingest("beat", beat_tree, on_dask, executor="dask", scheduler=cluster.scheduler_address)
    assert report.n_sequences == 6 and validate_store(on_dask) == []
    reference = store_contents(serial)
    frame_chunks = [k for k in reference if k.startswith("beat/frames/c/")]
    assert len(frame_chunks) > 12, "sequences must span several chunks for workers to write whole ones"
    for other in (pool, on_dask):
        contents = store_contents(other)
        assert contents.keys() == reference.keys()
        different = [k for k in reference if contents[k] != reference[k]]
        assert not different, f"{other.name} differs from the serial store in {different[:5]}"


def test_losing_a_worker_mid_ingest_loses_nothing(beat_tree, cluster, tmp_path):
    ingest("beat", beat_tree, tmp_path / "serial.zarr")
    killed: list[int] = []
    with distributed.Client(cluster.scheduler_address, timeout=TIMEOUT_S) as watcher:
        pids = watcher.run(os.getpid)

        def kill_a_busy_worker(done: int, total: int) -> None:
            if done == 2 and not killed:
                busy = {w: len(keys) for w, keys in watcher.has_what().items()}
                for worker, tasks in watcher.processing().items():
                    busy[worker] = busy.get(worker, 0) + len(tasks)
                worker = max(sorted(busy), key=lambda w: busy[w])
                assert busy[worker] > 0, "no worker holds or runs a task of the remaining items"
                os.kill(pids[worker], signal.SIGKILL)
                killed.append(pids[worker])

        report = ingest("beat", beat_tree, tmp_path / "dask.zarr", scheduler=cluster.scheduler_address, on_progress=kill_a_busy_worker)
        watcher.wait_for_workers(2, timeout=TIMEOUT_S)  # the nanny restarts it for the next tests
    assert killed and report.n_sequences == 6
    assert store_contents(tmp_path / "dask.zarr") == store_contents(tmp_path / "serial.zarr")


def test_interrupted_dask_ingest_resumes_to_the_same_bytes(beat_tree, cluster, tmp_path):
    store = tmp_path / "s.zarr"

    def interrupt_after_three(done: int, total: int) -> None:
        if done == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        ingest("beat", beat_tree, store, scheduler=cluster.scheduler_address, on_progress=interrupt_after_three)
    assert not store.exists() and partial_path(store, "beat").exists()
    report = ingest("beat", beat_tree, store, scheduler=cluster.scheduler_address)
    assert report.resumed_from == 3 and report.n_sequences == 6
    ingest("beat", beat_tree, tmp_path / "serial.zarr")
    assert store_contents(store) == store_contents(tmp_path / "serial.zarr")


def test_bad_file_is_named_and_skip_bad_skips_on_dask_workers(tmp_path, cluster):
    src = tmp_path / "beat_src"
    assert runner.invoke(app, ["synth", "beat", str(src), "--subjects", "1", "--sentences", "3", "--seconds", "1"]).exit_code == 0
    bad = sorted(src.rglob("*.json"))[1]
    bad.write_text('{"names": ["jawOpen"], "frames": [[1.0, ')  # torn JSON
    store = tmp_path / "s.zarr"
    with pytest.raises(FormatError) as info:
        ingest("beat", src, store, scheduler=cluster.scheduler_address)
    assert bad.name in str(info.value)
    result = runner.invoke(app, ["ingest", "beat", str(src), "--out", f"file://{store}", "--executor", "dask",
                                 "--scheduler", cluster.scheduler_address, "--skip-bad", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout[result.stdout.index("{"):])
    assert report["n_sequences"] == 2 and [s["name"] for s in report["skipped"]] == [bad.stem]
    assert bad.name in report["skipped"][0]["source"] and validate_store(store) == []


def test_executor_options_are_checked(tmp_path):
    src = tmp_path / "missing"
    for args, needle in ((["--executor", "processes", "--scheduler", "tcp://127.0.0.1:1"], "only --executor dask"),
                         (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "brings its own workers"),
                         (["--executor", "local", "--workers", "2"], "local runs in this process"),
                         (["--executor", "threads"], "threads")):
        result = runner.invoke(app, ["ingest", "beat", str(src), "--out", str(tmp_path / "s.zarr"), *args])
        assert result.exit_code != 0 and needle in (str(result.exception) + result.output), args
    with pytest.raises(Exception, match="object-store URLs are not supported"):
        ingest("beat", "s3://bucket/beat", tmp_path / "s.zarr")


def test_missing_dask_names_the_extra(monkeypatch, tmp_path):
    import sys

    from fdtools.errors import ConfigError

    monkeypatch.setitem(sys.modules, "distributed", None)
    monkeypatch.delitem(sys.modules, "fdtools._dask", raising=False)
    src = tmp_path / "beat_src"
    assert runner.invoke(app, ["synth", "beat", str(src), "--subjects", "1", "--sentences", "1", "--seconds", "1"]).exit_code == 0
    with pytest.raises(ConfigError, match=r"fdtools\[dask\]"):
        ingest("beat", src, tmp_path / "s.zarr", executor="dask")


def test_features_on_dask_match_the_local_cache(beat_tree, tmp_path):
    import shutil

    import numpy as np

    import fdtools

    base = tmp_path / "base.zarr"
    ingest("beat", beat_tree, base)
    keys = {}
    # worker threads of this process: they share its imported torch (worker processes would import it again)
    threads = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None, silence_logs=50)
    with threads:
        for label, args in (("local", []), ("dask", ["--executor", "dask", "--scheduler", threads.scheduler_address])):
            store = tmp_path / f"{label}.zarr"
            shutil.copytree(base, store)
            result = runner.invoke(app, ["features", str(store), "--encoder", "logmel", "--json", *args])
            assert result.exit_code == 0, result.output
            keys[label] = json.loads(result.stdout[result.stdout.index("{"):])["results"][0]["key"]
    assert keys["local"] == keys["dask"]
    local, on_dask = (fdtools.open_store(tmp_path / f"{k}.zarr")["beat"] for k in ("local", "dask"))
    for name in local.sequences:
        np.testing.assert_array_equal(on_dask.features(keys["dask"]).get(name), local.features(keys["local"]).get(name))
