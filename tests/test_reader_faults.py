"""Readers never lose data silently: filled frames are marked and counted, inconsistent takes fail naming their file."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import fdtools
from fdtools.cli import app
from fdtools.errors import FormatError
from fdtools.ingest import ingest
from fdtools.store.validate import validate_store

runner = CliRunner()


def _synth(tmp_path: Path, fmt: str, *args: str) -> Path:
    src = tmp_path / f"src_{fmt}"
    result = runner.invoke(app, ["synth", fmt, str(src), *args])
    assert result.exit_code == 0, result.output
    return src


# -- Live Link Face ------------------------------------------------------------------------------

def _real_llf(tmp_path: Path, shared_data: Path) -> Path:
    source = shared_data / "livelinkface" / "S07-001.csv"
    if not source.is_file():
        pytest.skip("shared data (livelinkface/S07-001.csv) not available")
    src = tmp_path / "llf"
    src.mkdir()
    shutil.copy(source, src / "S07-001.csv")
    return src / "S07-001.csv"


def test_llf_tracking_loss_rows_ingest_filled_masked_and_counted(tmp_path, shared_data):
    path = _real_llf(tmp_path, shared_data)
    lines = path.read_text().splitlines()
    lost = [10, 11, 12, 500]  # data rows (1-based after the header) that lose tracking
    for k in lost:
        lines[k] = lines[k].split(",")[0] + ",0"  # a timecode and a zero count, no values
    path.write_text("\n".join(lines) + "\n")
    store = tmp_path / "s.zarr"
    report = ingest("livelink", path.parent, store)
    seq = fdtools.open_store(store)["livelink"].sequence("S07-001")
    assert seq.n_frames == 2030 and report.n_filled_frames == 2 + len(lost)
    invalid = np.flatnonzero(seq.valid == 0)
    assert set(k - 1 for k in lost) <= set(invalid.tolist())
    assert seq.notes["tracking_loss_rows"] == len(lost) and seq.notes["filled_frames"] == 2 + len(lost)
    assert any("6 of 2030 frames filled" in w and "4 tracking-loss rows" in w for w in report.warnings)
    frames = seq.frames
    assert np.isfinite(frames).all()
    np.testing.assert_allclose(frames[10], frames[9] + (frames[12] - frames[9]) / 3 * 1, atol=1e-5)  # interpolated
    assert validate_store(store) == []


def test_llf_take_without_its_wav_when_others_have_one(tmp_path):
    src = _synth(tmp_path, "livelink", "--subjects", "1", "--sentences", "2", "--seconds", "1")
    wav = sorted(src.rglob("*.wav"))[1]
    wav.unlink()
    with pytest.raises(FormatError) as info:
        ingest("livelink", src, tmp_path / "s.zarr")
    assert wav.name in str(info.value) and "audio file missing" in str(info.value)


@pytest.mark.parametrize("content", [b"", b"RIFF\x00\x00\x00\x00WAVE", b"not audio at all"])
def test_empty_or_unreadable_audio_is_an_error_naming_it(tmp_path, content):
    src = _synth(tmp_path, "livelink", "--subjects", "1", "--sentences", "2", "--seconds", "1")
    wav = sorted(src.rglob("*.wav"))[0]
    wav.write_bytes(content)
    with pytest.raises(FormatError) as info:
        ingest("livelink", src, tmp_path / "s.zarr")
    assert wav.name in str(info.value)
    report = ingest("livelink", src, tmp_path / "s.zarr", skip_bad=True)
    assert report.n_sequences == 1 and report.skipped[0]["name"] == wav.stem


def test_take_at_another_frame_rate_fails(tmp_path):
    src = _synth(tmp_path, "livelink", "--subjects", "1", "--sentences", "2", "--seconds", "1")
    csv_path = sorted(src.rglob("*.csv"))[1]
    lines = csv_path.read_text().splitlines()
    kept = [lines[0]] + lines[1::2]  # every other row: 15 fps timecodes
    csv_path.write_text("\n".join(kept) + "\n")
    with pytest.raises(FormatError) as info:
        ingest("livelink", src, tmp_path / "s.zarr")
    assert csv_path.name in str(info.value) and "fps" in str(info.value)


def test_out_of_range_blendshape_weight_fails(tmp_path):
    src = _synth(tmp_path, "beat", "--subjects", "1", "--sentences", "2", "--seconds", "1")
    path = sorted(src.rglob("*.json"))[0]
    data = json.loads(path.read_text())
    data["frames"][3]["weights"][5] = 7.5
    path.write_text(json.dumps(data))
    with pytest.raises(FormatError) as info:
        ingest("beat", src, tmp_path / "s.zarr")
    assert path.name in str(info.value) and "outside its range" in str(info.value)


# -- stale handles -------------------------------------------------------------------------------

def test_handle_opened_before_an_overwrite_raises_stale(tmp_path):
    from fdtools.errors import StaleStoreError

    src = _synth(tmp_path, "beat", "--subjects", "1", "--sentences", "2", "--seconds", "1")
    store = tmp_path / "s.zarr"
    ingest("beat", src, store)
    ds = fdtools.open_store(store)["beat"]
    seq = ds.sequence(ds.sequences[0])
    before = seq.read_frames(0, 5)
    ingest("beat", src, store, overwrite=True)
    for read in (lambda: seq.read_frames(0, 5), lambda: seq.audio, lambda: seq.timestamps, lambda: seq.valid):
        with pytest.raises(StaleStoreError, match="replaced or removed"):
            read()
    fresh = fdtools.open_store(store)["beat"]
    np.testing.assert_array_equal(fresh.sequence(fresh.sequences[0]).read_frames(0, 5), before)


# -- frames missing inside a sequence --------------------------------------------------------------

def test_maya_file_with_lost_rows_fails_naming_it(tmp_path):
    src = _synth(tmp_path, "maya", "--subjects", "1", "--sentences", "1", "--seconds", "2")
    path = sorted(src.rglob("*-v2.csv"))[0]
    lines = path.read_text().splitlines()
    del lines[5]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError) as info:
        ingest("maya", src, tmp_path / "s.zarr")
    assert path.name in str(info.value) and "rows" in str(info.value)


def test_meshseq_missing_frame_fails_or_fills(tmp_path):
    src = _synth(tmp_path, "meshseq", "--subjects", "1", "--sentences", "1", "--seconds", "1", "--vertices", "50")
    folder = next(p for p in sorted(src.iterdir()) if p.is_dir() and any(p.glob("*.obj")) and p.name not in ("templates", "regions"))
    frames = sorted(p for p in folder.iterdir() if p.suffix in (".obj", ".ply"))
    frames[3].unlink()
    with pytest.raises(FormatError, match="missing inside the sequence"):
        ingest("meshseq", src, tmp_path / "s.zarr")
    report = ingest("meshseq", src, tmp_path / "s.zarr", options={"fill_gaps": True})
    seq = fdtools.open_store(tmp_path / "s.zarr")["meshseq"].sequence(folder.name)
    assert report.n_filled_frames == 1 and seq.valid.tolist().count(0) == 1 and seq.n_frames == len(frames)
    assert validate_store(tmp_path / "s.zarr") == []


# -- symlinks and resumed ingests ------------------------------------------------------------------

def test_symlink_leaving_the_source_tree_is_refused_unless_asked(tmp_path):
    import os

    src = _synth(tmp_path, "beat", "--subjects", "1", "--sentences", "2", "--seconds", "1")
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    wav = sorted(src.rglob("*.wav"))[0]
    shutil.move(wav, outside / wav.name)
    os.symlink(outside / wav.name, wav)
    with pytest.raises(FormatError) as info:
        ingest("beat", src, tmp_path / "s.zarr")
    assert wav.name in str(info.value) and "symlink leaves the source tree" in str(info.value)
    report = ingest("beat", src, tmp_path / "s.zarr", follow_symlinks=True)
    assert report.n_sequences == 2


def _interrupted(src: Path, store: Path, fmt: str = "beat", after: int = 2, **kw):
    def stop(done: int, total: int) -> None:
        if done == after:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        ingest(fmt, src, store, on_progress=stop, **kw)


def test_resume_restarts_when_a_written_source_changed(tmp_path):
    import os

    src = _synth(tmp_path, "beat", "--subjects", "1", "--sentences", "4", "--seconds", "1")
    store = tmp_path / "s.zarr"
    _interrupted(src, store)
    first = sorted(src.rglob("*.json"))[0]
    data = json.loads(first.read_text())
    data["frames"][0]["weights"][0] = 0.123
    first.write_text(json.dumps(data))
    os.utime(first, ns=(first.stat().st_atime_ns, first.stat().st_mtime_ns + 10**9))
    report = ingest("beat", src, store)
    assert report.resumed_from == 0 and any("changed since the interrupted ingest" in w for w in report.warnings)
    ds = fdtools.open_store(store)["beat"]
    fresh = tmp_path / "fresh.zarr"
    ingest("beat", src, fresh)
    np.testing.assert_array_equal(ds.sequence(first.stem).frames, fdtools.open_store(fresh)["beat"].sequence(first.stem).frames)


def test_resume_retries_a_skipped_item_once_fixed(tmp_path):
    src = _synth(tmp_path, "beat", "--subjects", "1", "--sentences", "4", "--seconds", "1")
    store = tmp_path / "s.zarr"
    bad = sorted(src.rglob("*.json"))[0]
    good = bad.read_bytes()
    bad.write_text("{")
    _interrupted(src, store, after=2, skip_bad=True)
    bad.write_bytes(good)
    report = ingest("beat", src, store, skip_bad=True)
    assert report.resumed_from == 1 and report.skipped == [] and report.n_sequences == 4


# -- wrong types ---------------------------------------------------------------------------------

@pytest.mark.parametrize("rate", ["22000", 22000.5, float("nan"), True, None])
def test_vocaset_sample_rate_of_the_wrong_type_fails(tmp_path, rate):
    import pickle

    src = _synth(tmp_path, "vocaset", "--subjects", "2", "--sentences", "1", "--seconds", "1", "--vertices", "60")
    path = src / "raw_audio_fixed.pkl"
    data = pickle.loads(path.read_bytes())
    subject = sorted(data)[0]
    sentence = sorted(data[subject])[0]
    data[subject][sentence]["sample_rate"] = rate
    path.write_bytes(pickle.dumps(data))
    with pytest.raises(FormatError) as info:
        ingest("vocaset", src, tmp_path / "s.zarr", options={"vertices": 60})
    assert "raw_audio_fixed.pkl" in str(info.value) and "sample rate" in str(info.value)


def test_truncated_wav_is_an_error_not_shorter_audio(tmp_path):
    from fdtools.audio.io import load_wav, write_wav

    path = tmp_path / "a.wav"
    write_wav(path, np.zeros(16000, np.float32), 16000)
    path.write_bytes(path.read_bytes()[:20000])
    with pytest.raises(FormatError, match="truncated: the data chunk declares 32000 bytes"):
        load_wav(path)
