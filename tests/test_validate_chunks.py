"""validate finds lost data: deleted, zeroed, truncated or bit-flipped chunks, named by sequence."""

from __future__ import annotations

import json
import time

import pytest
from typer.testing import CliRunner

import fdtools
from fdtools.cli import app
from fdtools.store import layout as L
from fdtools.store.validate import validate_store
from tests.store_factory import rig_description, write_toy

runner = CliRunner()


@pytest.fixture
def store(tmp_path, monkeypatch):
    """A rig store with many small chunks: 16 frames and 0.5 s of audio per chunk."""
    monkeypatch.setattr(L, "FRAME_CHUNK_BYTES", 16 * 4 * 4)
    monkeypatch.setattr(L, "AUDIO_CHUNK_SAMPLES", 8000)
    path = tmp_path / "r.zarr"
    write_toy(path, "r", rig_description(), n=5)
    assert validate_store(path) == []
    return path


def _owners(store, kind: str, index: int, chunk_rows: int) -> set[str]:
    ds = fdtools.open_store(store)["r"]
    t = ds.table
    start, stop = index * chunk_rows, (index + 1) * chunk_rows
    off, cnt = t[f"{kind}_offset"], t[f"{kind}_count"]
    return {n for n, o, c in zip(t["name"], off, cnt) if o < stop and o + c > start}



def _chunk_file(store, array, index):
    path = store / "r" / array / "c" / str(index)
    return path / "0" if array == L.FRAMES else path


def _damaged_line(problems, array):
    lines = [p for p in problems if p.startswith(f"r: {array}: damaged sequences: ")]
    assert lines, problems
    return set(lines[0].split(": ", 3)[3].split(", "))


@pytest.mark.parametrize("damage", ["delete", "zero", "flip", "truncate"])
@pytest.mark.parametrize("array,kind,rows", [(L.FRAMES, "frame", 16), (L.AUDIO, "audio", 8000)])
def test_damaged_chunk_is_found_and_its_sequences_named(store, damage, array, kind, rows):
    index = 3
    chunk = _chunk_file(store, array, index)
    data = bytearray(chunk.read_bytes())
    if damage == "delete":
        chunk.unlink()
    elif damage == "zero":
        chunk.write_bytes(bytes(len(data)))
    elif damage == "flip":
        data[len(data) // 2] ^= 0x10
        chunk.write_bytes(bytes(data))
    else:
        chunk.write_bytes(bytes(data[: len(data) // 2]))
    problems = validate_store(store)
    assert any(f"{array}: chunk {index} " in p for p in problems), problems
    assert _damaged_line(problems, array) == _owners(store, kind, index, rows)
    quick = validate_store(store, quick=True)
    assert bool(quick) == (damage in ("delete", "truncate"))  # quick mode reads no data


def _last_chunk(store, array) -> int:
    return max(int(p.name) for p in (store / "r" / array / "c").iterdir())


@pytest.mark.parametrize("where", ["first", "last"])
@pytest.mark.parametrize("array,kind,rows", [(L.FRAMES, "frame", 16), (L.AUDIO, "audio", 8000)])
def test_a_bit_flip_in_the_first_or_last_chunk_is_found(store, where, array, kind, rows):
    last = _last_chunk(store, array)
    assert last > 3  # the store has chunks on either side of the middle one the test above damages
    index = 0 if where == "first" else last
    chunk = _chunk_file(store, array, index)
    data = bytearray(chunk.read_bytes())
    data[2] ^= 0x10  # in the chunk's first value: the last chunk is partial, its tail is padding, not data
    chunk.write_bytes(bytes(data))
    problems = validate_store(store)
    assert any(f"{array}: chunk {index} " in p and "checksum mismatch" in p for p in problems), problems
    assert _damaged_line(problems, array) == _owners(store, kind, index, rows)


@pytest.mark.parametrize("array", [L.TIMESTAMPS, L.VALID])
def test_frame_side_arrays_are_checked_too(store, array):
    _chunk_file(store, array, 0).unlink()
    problems = validate_store(store)
    assert any(p.startswith(f"r: {array}: chunk 0 ") for p in problems), problems


def test_missing_checksums_are_a_problem(store):
    import shutil

    shutil.rmtree(store / "r" / L.CHECKSUMS / L.FRAMES)
    assert any("no checksums stored" in p for p in validate_store(store))


def test_inflated_shape_is_reported_without_reading(store):
    meta_path = store / "r" / L.FRAMES / "zarr.json"
    meta = json.loads(meta_path.read_text())
    meta["shape"][0] = 10**12
    meta_path.write_text(json.dumps(meta))
    started = time.monotonic()
    problems = validate_store(store)
    assert time.monotonic() - started < 20
    assert any("metadata declares 1000000000000 rows" in p for p in problems), problems


def test_cli_lists_damage_and_fails(store):
    _chunk_file(store, L.FRAMES, 1).unlink()
    result = runner.invoke(app, ["validate", str(store), "--json"])
    assert result.exit_code == 1
    doc = json.loads(result.stdout)
    assert not doc["valid"] and any("damaged sequences" in p for p in doc["problems"])


def test_streamed_sequences_carry_checksums_and_mask(tmp_path, monkeypatch):
    import numpy as np

    from fdtools.store import DatasetWriter
    from tests.store_factory import toy_sequences

    monkeypatch.setattr(L, "FRAME_CHUNK_BYTES", 16 * 4 * 4)
    desc = rig_description()
    path = tmp_path / "streamed.zarr"
    with DatasetWriter(path, "r", desc, provenance={"command": "test"}) as writer:
        for seq in toy_sequences(desc, 3):
            writer.add_streamed(seq, (seq.frames[i:i + 7] for i in range(0, len(seq.frames), 7)))
    assert validate_store(path) == []
    ds = fdtools.open_store(path)["r"]
    seq = ds.sequence(ds.sequences[1])
    assert seq.valid.shape == (seq.n_frames,) and seq.valid.all()
    assert np.isfinite(seq.frames).all()
