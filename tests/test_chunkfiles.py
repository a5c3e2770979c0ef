"""The direct chunk-file read path returns exactly what zarr returns, and steps aside where it must."""

from __future__ import annotations

import numpy as np
import zarr

import fdtools
from fdtools.store._chunkfiles import ChunkFiles
from tests.store_factory import rig_description, vertex_description, write_toy


def test_raw_reads_equal_zarr_reads(tmp_path):
    store_path = tmp_path / "s.zarr"
    write_toy(store_path, "v", vertex_description(), n=5)
    write_toy(store_path, "r", rig_description(), n=5)
    rng = np.random.default_rng(0)
    for name in ("v", "r"):
        ds = fdtools.open_store(store_path)[name]
        assert ds._frames_raw is not None and ds._audio_raw is not None
        for array, raw in ((ds._frames, ds._frames_raw), (ds._audio, ds._audio_raw)):
            n = array.shape[0]
            for start, length in [(0, n), (n - 1, 1), *((int(rng.integers(0, n - 1)), int(rng.integers(1, 300))) for _ in range(40))]:
                stop = min(n, start + length)
                np.testing.assert_array_equal(raw.read(start, stop), array[start:stop])


def test_never_written_chunks_read_as_fill_value(tmp_path):
    array = zarr.create_array(str(tmp_path / "a.zarr"), shape=(100, 3), chunks=(10, 3), dtype="float32", compressors=None, fill_value=0.0)
    array[40:50] = np.ones((10, 3), np.float32)  # chunks 0-3 and 5-9 are never written
    raw = ChunkFiles.for_array(zarr.open_array(str(tmp_path / "a.zarr"), mode="r"))
    np.testing.assert_array_equal(raw.read(35, 55), array[35:55])


def test_compressed_or_zipped_arrays_use_zarr(tmp_path):
    compressed = zarr.create_array(str(tmp_path / "c.zarr"), shape=(10, 3), chunks=(5, 3), dtype="float32")  # zstd by default
    assert ChunkFiles.for_array(compressed) is None
    from fdtools.store.pack import pack_store

    store_path = tmp_path / "s.zarr"
    seqs = write_toy(store_path, "v", vertex_description(), n=2)
    with fdtools.open_store(pack_store(store_path, tmp_path / "s.zip")) as packed:
        ds = packed["v"]
        assert ds._frames_raw is None
        np.testing.assert_array_equal(ds.sequence(seqs[1].name).frames, seqs[1].frames)


def test_direct_chunk_writes_are_what_zarr_reads(tmp_path):
    from fdtools.store import DatasetWriter
    from tests.store_factory import toy_sequences

    store_path = tmp_path / "s.zarr"
    desc = rig_description()
    seqs = list(toy_sequences(desc, 9))
    writer = DatasetWriter(store_path, "r", desc, provenance={}, resume_key="k")
    assert writer._frames.raw is not None and writer._audio.raw is not None
    for i, seq in enumerate(seqs):
        writer.add(seq)
        if i in (2, 5):
            writer.checkpoint()  # partial tail chunks written, then completed by later appends
    writer.commit()
    ds = fdtools.open_store(store_path)["r"]
    frames = zarr.open_array(str(store_path / "r" / "frames"), mode="r")[:]  # through zarr's own codec path
    audio = zarr.open_array(str(store_path / "r" / "audio"), mode="r")[:]
    np.testing.assert_array_equal(frames, np.concatenate([s.frames for s in seqs]))
    np.testing.assert_array_equal(audio, np.concatenate([s.audio for s in seqs]))
    assert frames.shape[0] == ds.attrs["n_frames"]
