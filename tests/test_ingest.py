"""End to end: ``fdtools synth <format>`` -> ``fdtools ingest <format>`` -> a valid store, for every format."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import fdtools
from fdtools.cli import app
from fdtools.errors import FormatError
from fdtools.formats.base import SourceSequence
from fdtools.ingest import align_audio_and_frames, ingest
from fdtools.store.validate import validate_store
from fdtools.store.writer import partial_path

runner = CliRunner()

# format -> (synth args, ingest args); reduced meshes keep the tests fast.
CASES = {
    "biwi": (["--subjects", "2", "--sentences", "2", "--seconds", "2", "--vertices", "300"], ["--vertices", "300", "--regions", "{src}/regions"]),
    "vocaset": (["--subjects", "2", "--sentences", "2", "--seconds", "2", "--vertices", "300"], ["--vertices", "300", "--regions", "{src}/regions"]),
    "multiface": (["--subjects", "2", "--sentences", "2", "--seconds", "2", "--vertices", "300"], ["--vertices", "300", "--regions", "{src}/regions"]),
    "meshseq": (["--subjects", "2", "--sentences", "2", "--seconds", "2", "--vertices", "200"], ["--regions", "{src}/regions"]),
    "beat": (["--subjects", "2", "--sentences", "3", "--seconds", "2"], []),
    "maya": (["--subjects", "2", "--sentences", "2", "--seconds", "3"], []),
    "livelink": (["--subjects", "1", "--sentences", "2", "--seconds", "2"], []),
}


def synth_and_ingest(tmp_path: Path, fmt: str, store: Path, *extra: str) -> dict:
    synth_args, ingest_args = CASES[fmt]
    src = tmp_path / f"src_{fmt}"
    result = runner.invoke(app, ["synth", fmt, str(src), *synth_args])
    assert result.exit_code == 0, result.output
    args = [a.format(src=src) for a in ingest_args]
    result = runner.invoke(app, ["ingest", fmt, str(src), "--out", str(store), "--json", *args, *extra])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout[result.stdout.index("{"):])


@pytest.mark.parametrize("fmt", sorted(CASES))
def test_every_format_ingests_into_a_valid_store(tmp_path, fmt):
    store = tmp_path / "store.zarr"
    report = synth_and_ingest(tmp_path, fmt, store)
    assert report["n_sequences"] > 0 and report["skipped"] == []
    assert validate_store(store) == []
    ds = fdtools.open_store(store)[fmt]
    seq = ds.sequence(ds.sequences[0])
    assert seq.frames.shape == (seq.n_frames, ds.n_channels) and seq.frames.dtype == np.float32
    # one alignment rule for every format: audio covers the frames to within a frame
    assert abs(seq.n_samples - seq.n_frames * 16000 / seq.fps) <= 16000 / seq.fps
    if ds.kind == "vertex":
        assert seq.template.shape == (ds.n_vertices, 3) and ds.regions
        assert "lips" in ds.regions or "lips_soft" in ds.regions
    else:
        assert ds.channel_names and "mouth" in ds.channel_groups


def test_native_frame_rates_are_kept(tmp_path):
    store = tmp_path / "store.zarr"
    for fmt in ("vocaset", "beat"):
        synth_and_ingest(tmp_path, fmt, store)
    s = fdtools.open_store(store)
    assert s["vocaset"].fps == 60.0 and s["beat"].fps == 60.0  # nothing decimated to 30
    beat = s["beat"].sequence(s["beat"].sequences[0])
    np.testing.assert_allclose(np.diff(beat.timestamps), 1 / 60, atol=1e-6)


def test_two_datasets_in_one_store_with_parallel_workers(tmp_path):
    store = tmp_path / "store.zarr"
    synth_and_ingest(tmp_path, "biwi", store, "--workers", "2")
    synth_and_ingest(tmp_path, "beat", store, "--workers", "2")
    s = fdtools.open_store(store)
    assert s.datasets == ["biwi", "beat"] and validate_store(store) == []
    single = tmp_path / "single.zarr"
    synth_and_ingest(tmp_path, "biwi", single)
    a, b = fdtools.open_store(single)["biwi"], s["biwi"]
    assert a.sequences == b.sequences  # same order whatever the worker count
    np.testing.assert_array_equal(a.sequence(a.sequences[-1]).frames, b.sequence(b.sequences[-1]).frames)


def test_frames_are_sorted_numerically_not_by_listing(tmp_path):
    src = tmp_path / "src"
    assert runner.invoke(app, ["synth", "biwi", str(src), "--subjects", "1", "--sentences", "1", "--seconds", "2", "--vertices", "300"]).exit_code == 0
    from fdtools.formats.biwi import read_vl

    seq_dir = next(p for p in sorted((src / "faces").glob("*/*")) if p.is_dir() and p.name.startswith("e"))
    files = sorted(seq_dir.glob("frame_*.vl"), key=lambda p: int(p.stem.split("_")[1]))
    expected = np.stack([read_vl(p) for p in files]).reshape(len(files), -1)
    report = ingest("biwi", src, tmp_path / "s.zarr", options={"vertices": 300})
    ds = fdtools.open_store(tmp_path / "s.zarr")["biwi"]
    seq = ds.sequence(f"{seq_dir.parent.name}_{seq_dir.name}")
    np.testing.assert_array_equal(seq.frames, expected[: seq.n_frames])
    assert report.n_sequences == 1


def _corrupt_one_vl(src: Path) -> Path:
    victim = sorted((src / "faces").glob("*/e*/frame_*.vl"))[3]  # the default subset is emotional
    victim.write_bytes(victim.read_bytes()[:100])
    return victim


def test_bad_input_fails_before_anything_is_committed(tmp_path):
    src = tmp_path / "src"
    assert runner.invoke(app, ["synth", "biwi", str(src), "--subjects", "2", "--sentences", "2", "--seconds", "2", "--vertices", "300"]).exit_code == 0
    store = tmp_path / "s.zarr"
    synth_and_ingest(tmp_path, "beat", store)
    before = (store / "zarr.json").read_text()
    victim = _corrupt_one_vl(src)
    result = runner.invoke(app, ["ingest", "biwi", str(src), "--out", str(store), "--vertices", "300"])
    assert result.exit_code != 0
    assert isinstance(result.exception, FormatError) and str(victim) in str(result.exception)
    assert (store / "zarr.json").read_text() == before and fdtools.open_store(store).datasets == ["beat"]


def test_skip_bad_records_skipped_items(tmp_path):
    src = tmp_path / "src"
    assert runner.invoke(app, ["synth", "biwi", str(src), "--subjects", "2", "--sentences", "2", "--seconds", "2", "--vertices", "300"]).exit_code == 0
    _corrupt_one_vl(src)
    report = ingest("biwi", src, tmp_path / "s.zarr", options={"vertices": 300}, skip_bad=True)
    assert len(report.skipped) == 1 and "frame_" in report.skipped[0]["source"]
    ds = fdtools.open_store(tmp_path / "s.zarr")["biwi"]
    assert ds.attrs["provenance"]["skipped"][0]["name"] == report.skipped[0]["name"]
    assert report.skipped[0]["name"] not in ds.sequences and validate_store(tmp_path / "s.zarr") == []


def test_interrupted_ingest_resumes(tmp_path):
    src = tmp_path / "src"
    assert runner.invoke(app, ["synth", "beat", str(src), "--subjects", "2", "--sentences", "3", "--seconds", "2"]).exit_code == 0
    store = tmp_path / "s.zarr"

    def interrupt_after_three(done: int, total: int) -> None:
        if done == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        ingest("beat", src, store, on_progress=interrupt_after_three)
    assert not store.exists() and partial_path(store, "beat").exists()
    assert any("interrupted write" in p for p in validate_store(store))
    report = ingest("beat", src, store)
    assert report.resumed_from == 3 and report.n_sequences == 6
    assert not partial_path(store, "beat").exists() and validate_store(store) == []
    fresh = tmp_path / "fresh.zarr"
    ingest("beat", src, fresh)
    a, b = fdtools.open_store(store)["beat"], fdtools.open_store(fresh)["beat"]
    assert a.sequences == b.sequences
    for name in a.sequences:
        np.testing.assert_array_equal(a.sequence(name).frames, b.sequence(name).frames)
    np.testing.assert_allclose(a.stats["std"], b.stats["std"], rtol=1e-12)


def test_missing_source_and_empty_tree(tmp_path):
    result = runner.invoke(app, ["ingest", "beat", str(tmp_path / "nope"), "--out", str(tmp_path / "s.zarr")])
    assert result.exit_code != 0 and "not found" in str(result.exception)
    (tmp_path / "empty").mkdir()
    result = runner.invoke(app, ["ingest", "beat", str(tmp_path / "empty"), "--out", str(tmp_path / "s.zarr")])
    assert result.exit_code != 0 and not (tmp_path / "s.zarr").exists()


def test_real_live_link_capture(tmp_path, shared_data):
    src = tmp_path / "llf"
    src.mkdir()
    os.symlink(shared_data / "livelinkface" / "S07-001.csv", src / "S07-001.csv")
    report = ingest("livelink", src, tmp_path / "s.zarr", follow_symlinks=True)  # the link leaves the source tree
    ds = fdtools.open_store(tmp_path / "s.zarr")["livelink"]
    seq = ds.sequence("S07-001")
    assert report.n_frames == 2030 and seq.fps == 30.0 and ds.n_channels == 61  # 2028 rows + 2 dropped frames, filled
    assert report.n_filled_frames == 2 and int((seq.valid == 0).sum()) == 2 and ds.attrs["n_filled_frames"] == 2
    assert seq.n_samples == 0 and abs(seq.duration - 67.6) < 0.1
    assert "jawOpen" in ds.channel_names and validate_store(tmp_path / "s.zarr") == []


def _seq(n_frames: int, n_samples: int, fps: float = 25.0) -> SourceSequence:
    return SourceSequence(name="s", subject="a", frames=np.zeros((n_frames, 3), np.float32), fps=fps, source_file="s.wav", source_sha256="0",
                          audio=np.zeros(n_samples, np.float32))


def test_alignment_rule_trims_to_the_overlap():
    longer_audio, warning = align_audio_and_frames(_seq(50, 40000))  # 2.5 s audio, 2 s frames
    assert len(longer_audio.frames) == 50 and len(longer_audio.audio) == 32000 and warning is None
    assert longer_audio.notes["trimmed_samples"] == 8000
    shorter_audio, _ = align_audio_and_frames(_seq(50, 24000))  # 1.5 s audio: frame 37 starts at 1.48 s, inside it
    assert len(shorter_audio.frames) == 38 and len(shorter_audio.audio) == 24320
    assert shorter_audio.notes["trimmed_frames"] == 12 and shorter_audio.notes["padded_samples"] == 320
    assert shorter_audio.notes["alignment"] == "trimmed"
    _, warning = align_audio_and_frames(_seq(50, 16000 * 3), max_mismatch=0.5)
    assert warning and "trimmed to the overlap" in warning
    none, _ = align_audio_and_frames(SourceSequence(name="s", subject="a", frames=np.zeros((5, 3)), fps=30, source_file="x", source_sha256="0"))
    assert none.notes["audio"] == "none" and len(none.frames) == 5
