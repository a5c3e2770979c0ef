"""Store format v1: round trips, windowed reads, stats, splits, features, atomicity and resume."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fdtools
from fdtools.errors import StoreError, StoreVersionError
from fdtools.store import DatasetWriter
from fdtools.store.validate import validate_store
from fdtools.store.writer import partial_path
from tests.store_factory import rig_description, toy_sequences, vertex_description, write_toy


def test_vertex_round_trip(tmp_path):
    store_path = tmp_path / "s.zarr"
    desc = vertex_description()
    seqs = write_toy(store_path, "biwi", desc, n=7)
    store = fdtools.open_store(store_path)
    assert store.datasets == ["biwi"]
    ds = store["biwi"]
    assert ds.kind == "vertex" and ds.fps == 25.0 and ds.units == "mm"
    assert ds.n_vertices == 40 and ds.n_channels == 120 and ds.topology_id == "toy_40"
    assert ds.subjects == ["F1", "F2"]
    assert ds.sequences == [s.name for s in seqs]
    np.testing.assert_array_equal(ds.faces, desc.faces)
    np.testing.assert_array_equal(ds.regions["lips"], np.arange(10))
    for src in seqs:
        seq = ds.sequence(src.name)
        np.testing.assert_array_equal(seq.frames, src.frames)
        np.testing.assert_array_equal(seq.audio, src.audio)
        np.testing.assert_array_equal(seq.template, desc.templates[src.subject])
        assert seq.vertices.shape == (src.frames.shape[0], 40, 3)
        assert seq.subject == src.subject and seq.labels == src.labels and seq.sentence == src.sentence
        assert seq.timestamps is None
    assert validate_store(store_path) == []


def test_rig_round_trip_with_timestamps(tmp_path):
    store_path = tmp_path / "s.zarr"
    desc = rig_description()
    seqs = write_toy(store_path, "beat", desc, n=4)
    ds = fdtools.open_store(store_path)["beat"]
    assert ds.kind == "rig" and ds.channel_names == desc.channel_names and ds.n_vertices is None
    assert ds.templates == {} and ds.faces is None
    np.testing.assert_array_equal(ds.region_channels("mouth"), [0, 1])
    for src in seqs:
        seq = ds.sequence(src.name)
        np.testing.assert_array_equal(seq.frames, src.frames)
        np.testing.assert_allclose(seq.timestamps, src.timestamps)
    assert validate_store(store_path) == []


def test_windowed_reads_and_alignment(tmp_path):
    store_path = tmp_path / "s.zarr"
    seqs = write_toy(store_path, "v", vertex_description(), n=3)
    seq = fdtools.open_store(store_path)["v"].sequence(seqs[1].name)
    np.testing.assert_array_equal(seq.read_frames(5, 12), seqs[1].frames[5:12])
    frames, audio = seq.window(0.2, 0.6)  # 25 fps: frames 5..15, samples 3200..9600
    np.testing.assert_array_equal(frames, seqs[1].frames[5:15])
    np.testing.assert_array_equal(audio, seqs[1].audio[3200:9600])
    assert seq.read_frames(-3, 10**6).shape == seqs[1].frames.shape


def test_exact_streaming_stats(tmp_path):
    store_path = tmp_path / "s.zarr"
    desc = vertex_description()
    seqs = write_toy(store_path, "v", desc, n=6)
    ds = fdtools.open_store(store_path)["v"]
    allf = np.concatenate([s.frames for s in seqs]).astype(np.float64)
    np.testing.assert_allclose(ds.stats["mean"], allf.mean(0), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(ds.stats["std"], allf.std(0), rtol=1e-10)
    np.testing.assert_array_equal(ds.stats["min"], allf.min(0))
    np.testing.assert_array_equal(ds.stats["max"], allf.max(0))
    assert ds.stats["count"] == len(allf)
    disp = np.concatenate([s.frames.astype(np.float64) - desc.templates[s.subject].astype(np.float64).reshape(1, -1) for s in seqs])
    np.testing.assert_allclose(ds.stats_displacement["mean"], disp.mean(0), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(ds.stats_displacement["std"], disp.std(0), rtol=1e-9)
    np.testing.assert_allclose(ds.stats_displacement["min"], disp.min(0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ds.stats_displacement["max"], disp.max(0), rtol=1e-12, atol=1e-12)


def test_two_datasets_side_by_side(tmp_path):
    store_path = tmp_path / "s.zarr"
    write_toy(store_path, "biwi", vertex_description(), n=3)
    write_toy(store_path, "beat", rig_description(), n=2)
    store = fdtools.open_store(store_path)
    assert store.datasets == ["biwi", "beat"]
    assert [p["dataset"] for p in store.attrs["provenance"]] == ["biwi", "beat"]
    assert validate_store(store_path) == []
    with pytest.raises(StoreError, match="already exists"):
        write_toy(store_path, "beat", rig_description(), n=2)


def test_splits_and_features_are_recorded(tmp_path):
    store_path = tmp_path / "s.zarr"
    write_toy(store_path, "v", vertex_description(), n=4)
    ds = fdtools.open_store(store_path, mode="r+")["v"]
    names = ds.sequences
    info = ds.write_split("toy", {"train": names[:3], "test": names[3:]}, params={"by": "sequence"}, seed=3)
    assert info["counts"] == {"train": 3, "test": 1}
    again = fdtools.open_store(store_path)["v"]
    assert again.splits == {"toy": {"train": names[:3], "test": names[3:]}}
    assert again.split_info("toy")["seed"] == 3 and again.split_info("toy")["hash"] == info["hash"]
    with pytest.raises(StoreError, match="unknown sequences"):
        ds.write_split("bad", {"train": ["nope"]})
    with pytest.raises(StoreError, match="read-only"):
        again.write_split("x", {"train": names})
    ds.write_features("mel", ((n, np.full((3 + i, 5), i, np.float32)) for i, n in enumerate(names)), attrs={"encoder": "mel"})
    fs = fdtools.open_store(store_path)["v"].features("mel")
    assert fs.attrs["dim"] == 5 and fs.attrs["encoder"] == "mel"
    np.testing.assert_array_equal(fs.get(names[2]), np.full((5, 5), 2, np.float32))
    assert validate_store(store_path) == []


def test_failed_write_leaves_existing_store_untouched(tmp_path):
    store_path = tmp_path / "s.zarr"
    write_toy(store_path, "biwi", vertex_description(), n=3)
    before = (store_path / "zarr.json").read_text()
    desc = rig_description()
    with pytest.raises(RuntimeError):
        with DatasetWriter(store_path, "beat", desc, provenance={"command": "t"}, resume_key="k") as writer:
            for seq in toy_sequences(desc, 2):
                writer.add(seq)
            raise RuntimeError("crash")
    assert (store_path / "zarr.json").read_text() == before
    assert fdtools.open_store(store_path).datasets == ["biwi"]
    assert partial_path(store_path, "beat").exists()
    assert any("incomplete write" in p for p in validate_store(store_path))


def test_new_store_is_not_created_by_a_failed_write(tmp_path):
    store_path = tmp_path / "new.zarr"
    desc = vertex_description()
    with pytest.raises(RuntimeError):
        with DatasetWriter(store_path, "v", desc, provenance={"command": "t"}, resume_key="k") as writer:
            writer.add(next(toy_sequences(desc, 1)))
            raise RuntimeError("crash")
    assert not store_path.exists()
    problems = validate_store(store_path)
    assert len(problems) == 1 and "store not found" in problems[0] and "interrupted write" in problems[0]
    with pytest.raises(StoreError):
        fdtools.open_store(store_path)


CRASH_SCRIPT = """
import os, sys
sys.path.insert(0, {repo!r})
from tests.store_factory import vertex_description, toy_sequences
from fdtools.store import DatasetWriter
desc = vertex_description()
w = DatasetWriter({store!r}, "v", desc, provenance={{"command": "crash"}}, resume_key="same", checkpoint_seconds=1e9)
for i, seq in enumerate(toy_sequences(desc, 8)):
    w.add(seq)
    if i == 3:
        w.checkpoint()
    if i == 5:
        os._exit(9)  # hard crash: no cleanup, two sequences after the checkpoint are half-persisted
"""


def test_hard_crash_mid_write_then_resume(tmp_path):
    store_path = tmp_path / "s.zarr"
    repo = str(Path(__file__).resolve().parents[1])
    proc = subprocess.run([sys.executable, "-c", CRASH_SCRIPT.format(repo=repo, store=str(store_path))], capture_output=True, text=True)
    assert proc.returncode == 9, proc.stderr
    assert not store_path.exists()
    desc = vertex_description()
    seqs = list(toy_sequences(desc, 8))
    writer = DatasetWriter(store_path, "v", desc, provenance={"command": "resume"}, resume_key="same")
    assert writer.resumed_from == 4 and writer.done_names == {s.name for s in seqs[:4]}
    for seq in seqs:
        if seq.name not in writer.done_names:
            writer.add(seq)
    writer.commit()
    ds = fdtools.open_store(store_path)["v"]
    assert ds.sequences == [s.name for s in seqs]
    for src in seqs:
        np.testing.assert_array_equal(ds.sequence(src.name).frames, src.frames)
    allf = np.concatenate([s.frames for s in seqs]).astype(np.float64)
    np.testing.assert_allclose(ds.stats["mean"], allf.mean(0), rtol=1e-9, atol=1e-12)
    assert validate_store(store_path) == []


def test_resume_with_other_inputs_restarts(tmp_path):
    store_path = tmp_path / "s.zarr"
    desc = vertex_description()
    with pytest.raises(RuntimeError):
        with DatasetWriter(store_path, "v", desc, provenance={}, resume_key="a") as writer:
            writer.add(next(toy_sequences(desc, 1)))
            raise RuntimeError
    writer = DatasetWriter(store_path, "v", desc, provenance={}, resume_key="b")
    assert writer.resumed_from == 0 and writer.done_names == set()


def test_version_mismatch_is_reported(tmp_path):
    store_path = tmp_path / "s.zarr"
    write_toy(store_path, "v", vertex_description(), n=2)
    meta = json.loads((store_path / "zarr.json").read_text())
    meta["attributes"]["fdtools"]["version"] = 2
    (store_path / "zarr.json").write_text(json.dumps(meta))
    with pytest.raises(StoreVersionError, match="newer"):
        fdtools.open_store(store_path)


def test_packed_store_reads_the_same(tmp_path):
    from fdtools.store.pack import pack_store

    store_path = tmp_path / "s.zarr"
    seqs = write_toy(store_path, "v", vertex_description(), n=3)
    packed = pack_store(store_path, tmp_path / "s.zip")
    with fdtools.open_store(packed) as store:
        np.testing.assert_array_equal(store["v"].sequence(seqs[2].name).frames, seqs[2].frames)
        with pytest.raises(StoreError, match="read-only"):
            fdtools.open_store(packed, mode="r+")
    assert validate_store(packed) == []


def test_stats_over_a_subset_of_sequences(tmp_path):
    store_path = tmp_path / "s.zarr"
    desc = vertex_description()
    seqs = write_toy(store_path, "v", desc, n=6)
    ds = fdtools.open_store(store_path)["v"]
    subset = [s for s in seqs if s.name in ds.sequences[:4]]
    stats = ds.compute_stats(ds.sequences[:4])
    frames = np.concatenate([s.frames for s in subset]).astype(np.float64)
    np.testing.assert_allclose(stats["mean"], frames.mean(0), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(stats["std"], frames.std(0), rtol=1e-10)
    assert stats["count"] == len(frames)
    disp = ds.compute_stats(ds.sequences[:4], displacement=True)
    expected = np.concatenate([s.frames - desc.templates[s.subject].reshape(1, -1) for s in subset]).astype(np.float64)
    np.testing.assert_allclose(disp["mean"], expected.mean(0), rtol=1e-6, atol=1e-6)


def test_second_writer_of_the_same_dataset_is_refused(tmp_path):
    store_path = tmp_path / "s.zarr"
    desc = vertex_description()
    first = DatasetWriter(store_path, "v", desc, provenance={}, resume_key="k")
    with pytest.raises(StoreError, match="another fdtools process is writing"):
        DatasetWriter(store_path, "v", desc, provenance={}, resume_key="k")
    for seq in toy_sequences(desc, 2):
        first.add(seq)
    first.commit()
    assert validate_store(store_path) == []
    assert not list(tmp_path.glob(".*.lock")) or all(p.name == ".s.zarr.lock" for p in tmp_path.glob(".*.lock"))


SPLIT_SCRIPT = """
import sys
sys.path.insert(0, {repo!r})
import fdtools
ds = fdtools.open_store({store!r}, mode="r+")["v"]
for k in range(5):
    ds.write_split(f"p{worker}_{{k}}", {{"train": ds.sequences[:2], "test": ds.sequences[2:]}})
"""


def test_concurrent_metadata_updates_lose_nothing(tmp_path):
    store_path = tmp_path / "s.zarr"
    write_toy(store_path, "v", vertex_description(), n=4)
    repo = str(Path(__file__).resolve().parents[1])
    procs = [subprocess.Popen([sys.executable, "-c", SPLIT_SCRIPT.format(repo=repo, store=str(store_path), worker=w)]) for w in range(4)]
    assert all(p.wait() == 0 for p in procs)
    splits = fdtools.open_store(store_path)["v"].splits
    assert sorted(splits) == sorted(f"p{w}_{k}" for w in range(4) for k in range(5))
