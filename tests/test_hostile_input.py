"""Every failure names its file in one line; hostile inputs stay within bounded time and memory."""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest
from typer.testing import CliRunner

from fdtools.cli import app
from fdtools.errors import ConfigError, FormatError, StoreError
from fdtools.ingest import ingest

runner = CliRunner()
REPO = Path(__file__).resolve().parents[1]


def _synth(tmp_path: Path, fmt: str, *args: str) -> Path:
    src = tmp_path / f"src_{fmt}"
    result = runner.invoke(app, ["synth", fmt, str(src), *args])
    assert result.exit_code == 0, result.output
    return src


def _cli(*args: str, preexec=None, timeout: int = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", "from fdtools.cli import main; main()", *args], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(REPO)}, timeout=timeout, preexec_fn=preexec)


def _one_line_error(proc: subprocess.CompletedProcess, needle: str) -> None:
    assert proc.returncode != 0, proc.stdout
    assert "Traceback" not in proc.stderr and "aborted" not in proc.stderr, proc.stderr
    assert needle in proc.stderr, proc.stderr


def test_zero_byte_npy_is_an_input_error_not_aborted(tmp_path):
    src = _synth(tmp_path, "vocaset", "--subjects", "2", "--sentences", "1", "--seconds", "1", "--vertices", "100")
    (src / "data_verts.npy").write_bytes(b"")
    proc = _cli("ingest", "vocaset", str(src), "--out", str(tmp_path / "s.zarr"), "--vertices", "100")
    _one_line_error(proc, "data_verts.npy")


def test_file_size_limit_while_writing_names_the_array(tmp_path):
    import resource
    import signal

    src = _synth(tmp_path, "beat", "--subjects", "1", "--sentences", "2", "--seconds", "1")

    def limit() -> None:  # like a full disk: writes beyond 256 KiB fail with EFBIG
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (256 << 10, 256 << 10))

    proc = _cli("ingest", "beat", str(src), "--out", str(tmp_path / "s.zarr"), preexec=limit)
    _one_line_error(proc, "cannot write")
    assert "frames" in proc.stderr or "audio" in proc.stderr
    assert not (tmp_path / "s.zarr").exists()


def test_corrupt_store_metadata_is_named(tmp_path):
    src = _synth(tmp_path, "beat", "--subjects", "1", "--sentences", "2", "--seconds", "1")
    store = tmp_path / "s.zarr"
    ingest("beat", src, store)
    (store / "zarr.json").write_text('{"zarr_format": 3, "node_type": "gr')
    with pytest.raises(StoreError, match="zarr.json"):
        ingest("beat", src, store, name="again")
    _one_line_error(_cli("info", str(store)), "zarr.json")
    _one_line_error(_cli("validate", str(store)), "zarr.json")


def test_deeply_nested_inputs_fail_cleanly(tmp_path):
    src = _synth(tmp_path, "beat", "--subjects", "1", "--sentences", "2", "--seconds", "1")
    path = sorted(src.rglob("*.json"))[0]
    path.write_text("[" * 200_000 + "]" * 200_000)
    with pytest.raises(FormatError) as info:
        ingest("beat", src, tmp_path / "s.zarr")
    assert path.name in str(info.value)
    pipeline = tmp_path / "deep.yaml"
    pipeline.write_text("a: " + "[" * 50_000 + "]" * 50_000 + "\n")
    from fdtools.pipeline import load_pipeline_document

    with pytest.raises(ConfigError, match="deep.yaml"):
        load_pipeline_document(pipeline)


def test_tar_member_declaring_a_huge_frame_is_refused_before_reading(tmp_path):
    src = _synth(tmp_path, "biwi", "--subjects", "1", "--sentences", "1", "--seconds", "1", "--vertices", "100")
    folder = next((src / "faces").glob("*/*"))
    archive = folder.with_suffix(".tar")
    with tarfile.open(archive, "w:gz") as tar:  # 64 MiB of zeros, about 64 KiB compressed
        info = tarfile.TarInfo("frame_001.vl")
        info.size = 64 << 20
        tar.addfile(info, io.BytesIO(bytes(info.size)))
    shutil.rmtree(folder)
    with pytest.raises(FormatError) as err:
        ingest("biwi", src, tmp_path / "s.zarr", options={"vertices": 100})
    assert "frame_001.vl" in str(err.value) and "declares" in str(err.value)


def test_ply_declaring_more_vertices_than_bytes_is_refused(tmp_path):
    from fdtools.formats.meshes import read_ply

    path = tmp_path / "bomb.ply"
    path.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\n"
                     b"property float z\nend_header\n" + bytes(24))
    with pytest.raises(FormatError, match="declares 4000000000 vertex elements"):
        read_ply(path)
    empty = tmp_path / "empty.ply"
    empty.write_bytes(b"")
    with pytest.raises(FormatError, match="empty file"):
        read_ply(empty)


def test_inflated_sequence_table_is_refused_not_allocated(tmp_path):
    import json
    import time

    import fdtools
    from fdtools.store.validate import validate_store

    src = _synth(tmp_path, "beat", "--subjects", "1", "--sentences", "2", "--seconds", "1")
    store = tmp_path / "s.zarr"
    ingest("beat", src, store)
    meta_path = store / "beat" / "sequences" / "frame_count" / "zarr.json"
    meta = json.loads(meta_path.read_text())
    meta["shape"] = [10**11]
    meta["chunk_grid"]["configuration"]["chunk_shape"] = [10**11]
    meta_path.write_text(json.dumps(meta))
    started = time.monotonic()
    assert any("sequences/frame_count: metadata declares shape" in p for p in validate_store(store))
    with pytest.raises(StoreError, match="frame_count"):
        fdtools.open_store(store)["beat"].sequences
    assert time.monotonic() - started < 30
