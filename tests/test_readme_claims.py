"""README claims, each proved by a test that fails when the claim breaks: training-split-only
normalisation, exact streaming statistics at real mesh sizes (also from ingest workers), and
``read_frames`` touching only the chunks it needs."""

from __future__ import annotations

import numpy as np
import pytest

import fdtools
from fdtools.formats.base import SourceSequence
from fdtools.store import DatasetWriter
from fdtools.store.stats import BLOCK_ELEMENTS
from tests.store_factory import vertex_description, write_toy

BIWI_CHANNELS = 23370 * 3  # 70110


def _sequence(name: str, subject: str, frames: np.ndarray, fps: float = 25.0, seed: int = 0) -> SourceSequence:
    audio = np.random.default_rng(seed).uniform(-0.5, 0.5, int(round(len(frames) * 16000 / fps))).astype(np.float32)
    return SourceSequence(name=name, subject=subject, sentence=name.split("_")[-1], frames=frames, fps=fps, source_file=f"src/{name}.bin",
                          source_sha256=f"{seed:064x}", audio=audio, audio_source_rate=16000, labels={}, timestamps=None)


def _assert_stats_equal_numpy(stats: dict, values: np.ndarray) -> None:
    """Streaming statistics vs numpy's two-pass float64 answer over the same values."""
    np.testing.assert_allclose(stats["mean"], values.mean(0), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(stats["std"], values.std(0), rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(stats["min"], values.min(0))
    np.testing.assert_array_equal(stats["max"], values.max(0))


# ---------------------------------------------------------------------------------------------- normalisation


def test_normalisation_statistics_come_from_the_training_split_only(tmp_path):
    """Held-out sequences are offset by +50: any leak moves the model's mean far from the train-only value."""
    from fdtools.pipeline import load_pipeline
    from fdtools.train.loop import Trainer

    desc = vertex_description(n_vertices=20)
    rng = np.random.default_rng(0)
    seqs = []
    for i in range(6):
        subject = ("F1", "F2")[i % 2]
        offset = 50.0 if i >= 4 else 0.0  # sequences 4 and 5 are held out
        frames = (desc.templates[subject].reshape(1, -1) + rng.normal(offset, 1.0 + i, (30 + 5 * i, desc.n_channels))).astype(np.float32)
        seqs.append(_sequence(f"{subject}_e{i + 1:02d}", subject, frames, seed=i))
    store = tmp_path / "s.zarr"
    with DatasetWriter(store, "v", desc, provenance={"command": "test"}, resume_key="leak") as writer:
        for seq in seqs:
            writer.add(seq)
    ds = fdtools.open_store(store, mode="r+")["v"]
    ds.write_split("leak", {"train": [s.name for s in seqs[:4]], "val": [seqs[4].name], "test": [seqs[5].name]}, params={}, seed=None)

    pipe = load_pipeline("biwi-demo", ["split.scheme=leak", "model.feature_dim=8", "model.gru_dim=8", "audio.options.dim=8",
                                       "train.device=cpu", "model.target=displacement", "model.normalize=standardize"])
    trainer = Trainer(pipe, store, tmp_path / "run", dataset="v")
    train_disp = np.concatenate([s.frames.astype(np.float64) - desc.templates[s.subject].reshape(1, -1) for s in seqs[:4]])
    mean, std = train_disp.mean(0), train_disp.std(0)
    floor = max(trainer.model_cfg.std_floor * std.mean(), 1e-8)
    np.testing.assert_allclose(trainer.model.target_mean.numpy(), mean, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(trainer.model.target_std.numpy(), np.maximum(std, floor), rtol=1e-5, atol=1e-6)
    # the store's all-sequence statistics (what a leak would give) are far away
    assert np.abs(np.asarray(ds.stats_displacement["mean"]) - mean).min() > 5.0


# ---------------------------------------------------------------------------------------------- streaming statistics


@pytest.mark.slow
def test_exact_streaming_stats_at_biwi_mesh_size(tmp_path):
    """70110 channels: the stats fold 14-row blocks, so every sequence here spans several blocks."""
    rows_per_block = BLOCK_ELEMENTS // BIWI_CHANNELS
    desc = vertex_description(n_vertices=BIWI_CHANNELS // 3)
    rng = np.random.default_rng(1)
    lengths = (3 * rows_per_block + 5, 2 * rows_per_block + 1, rows_per_block - 3)
    seqs = []
    for i, n in enumerate(lengths):
        subject = ("F1", "F2")[i % 2]
        # a large common offset: naive sum-of-squares accumulation loses the small variance
        frames = (1000.0 + desc.templates[subject].reshape(1, -1) + rng.normal(0, 0.01, (n, BIWI_CHANNELS))).astype(np.float32)
        seqs.append(_sequence(f"{subject}_e{i + 1:02d}", subject, frames, seed=i))
    store = tmp_path / "s.zarr"
    with DatasetWriter(store, "v", desc, provenance={"command": "test"}, resume_key="big") as writer:
        for seq in seqs:
            writer.add(seq)
    ds = fdtools.open_store(store)["v"]
    assert ds.n_channels == BIWI_CHANNELS and ds.stats["count"] == sum(lengths)
    values = np.concatenate([s.frames for s in seqs]).astype(np.float64)
    _assert_stats_equal_numpy(ds.stats, values)
    del values
    disp = np.concatenate([s.frames.astype(np.float64) - desc.templates[s.subject].astype(np.float64).reshape(1, -1) for s in seqs])
    np.testing.assert_allclose(ds.stats_displacement["mean"], disp.mean(0), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ds.stats_displacement["std"], disp.std(0), rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(ds.stats_displacement["min"], disp.min(0), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(ds.stats_displacement["max"], disp.max(0), rtol=1e-12, atol=1e-9)


@pytest.mark.slow
def test_ingest_workers_give_numpy_statistics_at_biwi_mesh_size(tmp_path):
    """Real-size BIWI synth through ``ingest --workers 2``: statistics of what the store holds, exactly."""
    from fdtools.ingest import ingest
    from fdtools.synth import get_synth

    write, _ = get_synth("biwi")
    write(tmp_path / "src", subjects=2, sentences=1, seconds=1.2, vertices=BIWI_CHANNELS // 3, seed=0)
    ingest("biwi", tmp_path / "src", tmp_path / "s.zarr", workers=2)
    ds = fdtools.open_store(tmp_path / "s.zarr")["biwi"]
    assert ds.n_channels == BIWI_CHANNELS
    seqs = [ds.sequence(n) for n in ds.sequences]
    assert max(s.n_frames for s in seqs) > 2 * (BLOCK_ELEMENTS // BIWI_CHANNELS)  # several stats blocks per sequence
    _assert_stats_equal_numpy(ds.stats, np.concatenate([s.frames for s in seqs]).astype(np.float64))
    disp = np.concatenate([s.frames.astype(np.float64) - np.asarray(s.template, np.float64).reshape(1, -1) for s in seqs])
    np.testing.assert_allclose(ds.stats_displacement["mean"], disp.mean(0), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ds.stats_displacement["std"], disp.std(0), rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(ds.stats_displacement["min"], disp.min(0), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(ds.stats_displacement["max"], disp.max(0), rtol=1e-12, atol=1e-9)


# ---------------------------------------------------------------------------------------------- chunk reads


@pytest.fixture
def small_frame_chunks(monkeypatch):
    """16-row frame chunks for the 120-channel toy mesh, so a sequence spans several chunks."""
    from fdtools.store import layout

    monkeypatch.setattr(layout, "FRAME_CHUNK_BYTES", 16 * 4 * vertex_description().n_channels)


def _frame_chunks_needed(ds, seq, start: int, stop: int) -> set[int]:
    rows = ds._frames.chunks[0]
    first, last = seq._f0 + start, seq._f0 + stop - 1
    return set(range(first // rows, last // rows + 1))


def test_read_frames_reads_only_the_chunks_it_needs(tmp_path, monkeypatch, small_frame_chunks):
    from fdtools.store._chunkfiles import ChunkFiles

    store = tmp_path / "s.zarr"
    seqs = write_toy(store, "v", vertex_description(), n=6)
    ds = fdtools.open_store(store)["v"]
    rows = ds._frames.chunks[0]
    seq = max((ds.sequence(n) for n in ds.sequences), key=lambda s: s.n_frames)
    assert rows == 16 and seq.n_frames > 3 * rows
    read: list[int] = []
    original = ChunkFiles._chunk_path

    def counting(self, index):
        if self is ds._frames_raw:
            read.append(index)
        return original(self, index)

    monkeypatch.setattr(ChunkFiles, "_chunk_path", counting)
    expected_frames = next(s for s in seqs if s.name == seq.name).frames
    for start, stop in ((0, seq.n_frames), (3, 9), (14, 37), (seq.n_frames - 2, seq.n_frames)):
        read.clear()
        np.testing.assert_array_equal(seq.read_frames(start, stop), expected_frames[start:stop])
        assert sorted(read) == sorted(_frame_chunks_needed(ds, seq, start, stop))  # each needed chunk once, no other


def test_read_frames_from_a_zipped_store_fetches_only_the_chunks_it_needs(tmp_path, monkeypatch, small_frame_chunks):
    from zarr.storage import ZipStore

    from fdtools.store.pack import pack_store

    store = tmp_path / "s.zarr"
    write_toy(store, "v", vertex_description(), n=6)
    packed = fdtools.open_store(pack_store(store, tmp_path / "s.zip"))
    ds = packed["v"]
    seq = max((ds.sequence(n) for n in ds.sequences), key=lambda s: s.n_frames)
    keys: list[str] = []
    original = ZipStore.get

    async def counting(self, key, *args, **kwargs):
        keys.append(key)
        return await original(self, key, *args, **kwargs)

    monkeypatch.setattr(ZipStore, "get", counting)
    assert ds._frames.chunks[0] == 16 and seq.n_frames > 40
    frames = seq.read_frames(14, 37)  # crosses two chunk boundaries
    assert frames.shape == (23, ds.n_channels)
    chunk_keys = {k for k in keys if "/frames/c/" in k or k.endswith("/frames/c")}
    read = {int(k.split("/c/")[1].split("/")[0]) for k in chunk_keys}
    assert read == _frame_chunks_needed(ds, seq, 14, 37) and len(read) >= 2
    assert not any("/audio/c/" in k for k in keys)  # and no audio chunk
    packed.close()
