"""No ground-truth frame is lost to sample-rate rounding at ingest (issue 11, item 1).

The rule (fdtools.ingest): every frame whose time i / fps lies inside the audio is kept, the audio is
padded by the sub-frame remainder, and only real mismatches (more than half a frame) trim anything;
all amounts are recorded in the sequence notes.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import fdtools
from fdtools.audio.io import load_wav, resample, write_wav
from fdtools.cli import app
from fdtools.formats import get_reader
from fdtools.formats.base import SourceSequence
from fdtools.ingest import align_audio_and_frames, ingest
from fdtools.store.validate import validate_store
from tests.test_ingest import CASES

runner = CliRunner()


def _seq(n_frames: int, n_samples: int, fps: float) -> SourceSequence:
    return SourceSequence(name="s", subject="a", frames=np.arange(n_frames * 3, dtype=np.float32).reshape(n_frames, 3), fps=fps,
                          source_file="s.wav", source_sha256="0", audio=np.ones(n_samples, np.float32),
                          timestamps=np.arange(n_frames) / fps)


def test_fourteen_frames_at_60_fps_with_22khz_audio_keep_every_frame():
    # 14 frames = 0.2333 s; 22 kHz holds 5133.3 samples, written as 5133; resampled to 16 kHz: 3733
    source = np.zeros(int(round(14 / 60 * 22000)), np.float32)
    audio = resample(source, 22000)
    assert len(audio) / 16000 * 60 < 14  # the old floor(seconds * fps) rule kept 13 frames
    seq, warning = align_audio_and_frames(replace_audio(_seq(14, 0, 60.0), audio))
    assert len(seq.frames) == 14 and warning is None
    assert len(seq.audio) == round(14 * 16000 / 60)
    assert seq.notes["trimmed_frames"] == 0 and seq.notes["alignment"] == "rounding"


def replace_audio(seq: SourceSequence, audio: np.ndarray) -> SourceSequence:
    seq.audio = np.asarray(audio, np.float32)
    return seq


@pytest.mark.parametrize("fps,rate", [(60.0, 22000), (25.0, 44100), (30.0, 48000), (60.0, 16000), (30.0, 22050)])
@pytest.mark.parametrize("n_frames", [1, 14, 37, 301])
def test_rounded_audio_never_loses_a_frame(fps, rate, n_frames):
    for rounding in (np.floor, np.round, np.ceil):
        n_source = int(rounding(n_frames / fps * rate))
        audio = resample(np.zeros(n_source, np.float32), rate)
        seq, _ = align_audio_and_frames(replace_audio(_seq(n_frames, 0, fps), audio))
        assert len(seq.frames) == n_frames, (rounding.__name__, len(audio))
        assert len(seq.audio) == round(n_frames * 16000 / fps)
        assert seq.notes["padded_samples"] == max(0, len(seq.audio) - len(audio))


def test_sub_frame_shortfall_is_padded_with_silence_and_recorded():
    seq, _ = align_audio_and_frames(_seq(10, 6000, 25.0))  # 10 frames need 6400 samples; 0.625 frame short
    assert len(seq.frames) == 10 and len(seq.audio) == 6400
    assert seq.notes["padded_samples"] == 400 and seq.notes["alignment"] == "padded"
    assert seq.audio[:6000].min() == 1 and seq.audio[6000:].max() == 0


def test_real_mismatches_are_trimmed_and_recorded():
    short, _ = align_audio_and_frames(_seq(50, 16000, 25.0))  # audio covers 25 frames exactly
    assert len(short.frames) == 25 and len(short.timestamps) == 25 and len(short.audio) == 16000
    assert short.notes["trimmed_frames"] == 25 and short.notes["padded_samples"] == 0 and short.notes["alignment"] == "trimmed"
    np.testing.assert_array_equal(short.frames, np.arange(75, dtype=np.float32).reshape(25, 3))
    long, _ = align_audio_and_frames(_seq(25, 16000 + 2000, 25.0))  # > half a frame (320 samples) too long
    assert len(long.frames) == 25 and len(long.audio) == 16000
    assert long.notes["trimmed_samples"] == 2000 and long.notes["alignment"] == "trimmed"
    rounding, _ = align_audio_and_frames(_seq(25, 16000 + 100, 25.0))  # within half a frame: rounding
    assert rounding.notes["alignment"] == "rounding" and rounding.notes["trimmed_samples"] == 100
    exact, _ = align_audio_and_frames(_seq(25, 16000, 25.0))
    assert exact.notes["alignment"] == "exact" and exact.notes["padded_samples"] == exact.notes["trimmed_samples"] == 0


@pytest.mark.parametrize("n_samples", [10, 640 * 11])  # 24 frames need 15360 samples; 11.x frames is under half
def test_audio_much_shorter_than_its_frames_is_refused_not_trimmed(n_samples):
    from fdtools.errors import FormatError
    from fdtools.ingest import MIN_AUDIO_FRACTION

    assert MIN_AUDIO_FRACTION == 0.5
    with pytest.raises(FormatError, match=r"covers under 50% of its 24 frames \(0.960 s\): not the audio of these frames"):
        align_audio_and_frames(_seq(24, n_samples, 25.0))
    kept, _ = align_audio_and_frames(_seq(24, 640 * 12, 25.0))  # exactly half: trimmed, with the usual notes
    assert len(kept.frames) == 12 and kept.notes["alignment"] == "trimmed"


def test_a_frame_past_the_end_of_the_audio_is_dropped():
    # the audio ends exactly where frame 10 would start: frame 10 is outside it
    seq, _ = align_audio_and_frames(_seq(11, 6400, 25.0))
    assert len(seq.frames) == 10 and seq.notes["trimmed_frames"] == 1 and seq.notes["padded_samples"] == 0


# -- every reader, on awkward lengths ---------------------------------------------------------------

# the source audio rate each test tree is rewritten at (a rate that does not divide 16 kHz per frame)
AWKWARD_RATES = {"biwi": 44100, "vocaset": 22000, "multiface": 48000, "meshseq": 22050, "beat": 16000, "maya": 44100, "livelink": 44100}


def _rewrite_audio_short(src: Path, fmt: str) -> dict[str, int]:
    """Rewrite every sequence's source audio one sample short of its frames' end; name -> source frame count."""
    reader = get_reader(fmt)(src, **({"vertices": 300} if fmt in ("biwi", "vocaset", "multiface") else {}))
    counts: dict[str, int] = {}
    rate = AWKWARD_RATES[fmt]
    rewritten = 0
    if fmt == "vocaset":
        path = src / "raw_audio_fixed.pkl"
        with open(path, "rb") as fh:
            audio = pickle.load(fh)
    for item in reader.items():
        seq = reader.load(item)
        n_frames = len(seq.frames)
        counts[item.name] = n_frames
        if seq.audio_file is None:
            continue
        n_samples = int(np.floor(n_frames / seq.fps * rate)) - 1
        samples = (np.sin(np.arange(n_samples) * 0.05) * 0.3).astype(np.float32)
        if fmt == "vocaset":
            sentence = item.name[len(item.subject) + 1:]
            audio[item.subject][sentence] = {"audio": (samples * 32767).astype(np.int16), "sample_rate": rate}
        else:
            write_wav(src / seq.audio_file, samples, rate)
            assert len(load_wav(src / seq.audio_file)[0]) == n_samples
        rewritten += 1
    if fmt == "vocaset":
        with open(path, "wb") as fh:
            pickle.dump(audio, fh, protocol=2)
    assert rewritten, f"{fmt}: the synthetic tree has no audio to rewrite"
    return counts


@pytest.mark.parametrize("fmt", sorted(AWKWARD_RATES))
def test_every_reader_keeps_every_source_frame(tmp_path, fmt):
    synth_args, ingest_args = CASES[fmt]
    src = tmp_path / "src"
    result = runner.invoke(app, ["synth", fmt, str(src), *synth_args])
    assert result.exit_code == 0, result.output
    counts = _rewrite_audio_short(src, fmt)
    options = {"vertices": 300} if fmt in ("biwi", "vocaset", "multiface") else {}
    store = tmp_path / "s.zarr"
    ingest(fmt, src, store, options=options)
    assert validate_store(store) == []
    ds = fdtools.open_store(store)[fmt]
    assert sorted(ds.sequences) == sorted(counts)
    for name, n_frames in counts.items():
        seq = ds.sequence(name)
        assert seq.n_frames == n_frames, f"{fmt}/{name}: {seq.n_frames} frames stored, {n_frames} in the source"
        assert seq.n_samples == round(n_frames * 16000 / seq.fps)
        assert seq.notes["trimmed_frames"] == 0 and seq.notes["alignment"] in ("rounding", "exact")
        assert seq.notes["padded_samples"] >= 0


def test_the_ingest_report_counts_alignment_outcomes(tmp_path):
    src = tmp_path / "src"
    assert runner.invoke(app, ["synth", "beat", str(src), "--subjects", "1", "--sentences", "2", "--seconds", "1"]).exit_code == 0
    counts = _rewrite_audio_short(src, "beat")
    result = runner.invoke(app, ["ingest", "beat", str(src), "--out", str(tmp_path / "s.zarr")])
    assert result.exit_code == 0, result.output
    assert "audio alignment: 2 rounding" in result.output and "0 frames trimmed" in result.output
    report = ingest("beat", src, tmp_path / "t.zarr")
    assert report.alignment == {"rounding": 2} and report.trimmed_frames == 0 and report.padded_samples >= 0
    assert report.n_frames == sum(counts.values())
