"""Live Link Face takes placed by their timecodes: the row rate, drop-frame and dropped rows found from the take."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from fdtools.cli import app
from fdtools.errors import ConfigError, FormatError
from fdtools.export.livelink import format_timecode
from fdtools.formats import get_reader
from fdtools.formats.timecode_grid import parse_labels, place_rows
from fdtools.rigs.arkit import LLF_52

TEST_DATA = Path(__file__).parent / "data" / "livelinkface"


def drop_frame_label(n: int) -> str:
    """SMPTE 29.97 drop-frame label of frame ``n`` (labels 00 and 01 skipped each minute but every tenth)."""
    tens, rest = divmod(n, 17982)
    n += 18 * tens + (2 * ((rest - 2) // 1798) if rest > 1 else 0)
    frames, seconds = n % 30, n // 30
    return f"{seconds // 3600:02d}:{seconds // 60 % 60:02d}:{seconds % 60:02d};{frames:02d}"


def write_take(folder: Path, labels: list[str], name: str = "T-001") -> Path:
    """A Live Link Face CSV whose first channel holds the row number (to see where each row lands)."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.csv"
    rest = ",".join(["0.1000000000"] * 51)
    lines = [",".join(["Timecode", "BlendShapeCount", *LLF_52])]
    lines += [f"{label},52,{k / 100000:.10f},{rest}" for k, label in enumerate(labels)]
    path.write_text("\n".join(lines) + "\n")
    return path


def ndf60_labels(start_s: float, times: np.ndarray) -> list[str]:
    return [format_timecode(start_s + float(t), 60) for t in times]


def load(folder: Path, **options):
    reader = get_reader("livelink")(folder, **options)
    return reader.load(reader.items()[0])


def test_the_reported_take_59_94_fps_against_a_60_fps_timecode(tmp_path):
    # the take: 11:54:29:19.804, :20.805, :21.806 ... a long take, so a fixed grid drifts off
    start = 11 * 3600 + 54 * 60 + 29
    for creep in (0.001, 0.0016):  # FF.mmm creeping 0.001 a row (59.94 fps) and 0.0016 (59.904 fps)
        times = (19.804 + np.arange(6000) * (1 + creep)) / 60
        labels = ndf60_labels(start, times)
        assert labels[0] == "11:54:29:19.804" and labels[1] == f"11:54:29:{20.804 + creep:06.3f}"
        seq = load(write_take(tmp_path / str(creep), labels))
        assert seq.fps == 59.94 and seq.frames.shape[0] == 6000 and seq.valid is None
        assert seq.notes["fps_from_timecode"] == pytest.approx(60 / (1 + creep), abs=1e-3) and seq.notes["timecode_base"] == 60
        np.testing.assert_allclose(seq.frames[:, 0], np.arange(6000) / 100000, atol=1e-7)  # every row in its own frame


def test_a_real_59_94_fps_take_kept_as_test_data():
    seq = load(TEST_DATA)
    assert seq.fps == 59.94 and seq.frames.shape == (328, 61) and seq.valid is None
    assert seq.notes["fps_from_timecode"] == pytest.approx(59.9635, abs=1e-3)
    assert seq.notes["timecode_max_deviation_frames"] < 0.01


def test_real_30_fps_capture_frames_are_rows_plus_dropped_rows(shared_data):
    path = shared_data / "livelinkface" / "S07-001.csv"
    if not path.is_file():
        pytest.skip("shared data (livelinkface/S07-001.csv) not available")
    seq = load(path)
    rows = len(path.read_text().splitlines()) - 1
    assert seq.fps == 30.0 and seq.frames.shape[0] == rows + seq.notes["dropped_rows"] == 2030
    assert int((~seq.valid).sum()) == seq.notes["dropped_rows"] == 2
    assert seq.notes["fps_from_timecode"] == pytest.approx(30.004, abs=1e-3)


@pytest.mark.parametrize("rate, expected", [(60.0, 60.0), (30.0, 30.0), (29.97, 29.97), (59.94, 59.94)])
def test_each_live_link_rate_is_told_apart(tmp_path, rate, expected):
    seq = load(write_take(tmp_path, ndf60_labels(1000.0, np.arange(2400) / rate)))
    assert seq.fps == expected and seq.frames.shape[0] == 2400 and seq.valid is None


@pytest.mark.parametrize("separator", [";", ":"])
def test_drop_frame_29_97_found_from_the_take(tmp_path, separator):
    # 29.97 fps on a drop-frame timecode across minute boundaries (labels ;00 ;01 skipped at 00:01 and 00:02)
    labels = [drop_frame_label(n).replace(";", separator) for n in range(1700, 1700 + 2400)]
    assert "00:01:00;02".replace(";", separator) in labels and "00:01:00;00".replace(";", separator) not in labels
    seq = load(write_take(tmp_path, labels))
    assert seq.fps == 29.97 and seq.notes["drop_frame"] is True and seq.notes["timecode_base"] == 30
    assert seq.frames.shape[0] == 2400 and seq.valid is None  # no spurious fills at the skipped labels


def test_non_drop_30_fps_across_minutes_is_not_taken_for_drop_frame(tmp_path):
    labels = [f"00:{n // 1800:02d}:{n // 30 % 60:02d}:{n % 30:02d}" for n in range(1700, 4100)]
    seq = load(write_take(tmp_path, labels))
    assert seq.fps == 30.0 and seq.notes["drop_frame"] is False and seq.frames.shape[0] == 2400 and seq.valid is None


def test_dropped_rows_are_filled_marked_and_nothing_shifts(tmp_path):
    times = np.arange(1200) / 60.0
    kept = np.setdiff1d(np.arange(1200), [100, 101, 700])
    labels = ndf60_labels(500.0, times[kept])
    seq = load(write_take(tmp_path, labels))
    assert seq.fps == 60.0 and seq.frames.shape[0] == len(kept) + 3 == 1200 and seq.notes["dropped_rows"] == 3
    assert np.flatnonzero(~seq.valid).tolist() == [100, 101, 700]
    np.testing.assert_allclose(seq.frames[kept, 0], np.arange(len(kept)) / 100000, atol=1e-7)


def test_jitter_up_to_the_stated_fraction_of_a_frame(tmp_path):
    rng = np.random.default_rng(3)
    times = (np.arange(1800) + rng.uniform(-0.2, 0.2, 1800)) / 60.0
    assert load(write_take(tmp_path / "a", ndf60_labels(0.5, times))).frames.shape[0] == 1800
    wild = (np.arange(1800) + rng.uniform(-0.35, 0.35, 1800)) / 60.0
    path = write_take(tmp_path / "b", ndf60_labels(0.5, wild))
    with pytest.raises(FormatError, match="0.25 frames of jitter"):
        load(path.parent)
    assert load(path.parent, jitter=0.4).frames.shape[0] == 1800
    for bad in (0, -0.1, 0.45, float("nan")):
        with pytest.raises(ConfigError, match="jitter must be in"):
            get_reader("livelink")(path.parent, jitter=bad)


def test_a_take_that_fits_no_rate_says_what_each_rate_missed_by(tmp_path):
    rng = np.random.default_rng(0)
    times = np.cumsum(rng.uniform(0.6, 1.4, 400)) / 41.0
    path = write_take(tmp_path / "take", ndf60_labels(10.0, times))
    with pytest.raises(FormatError) as info:
        load(path.parent)
    message = str(info.value)
    assert message.startswith(f"{path}: the timecodes fit no frame rate") and "\n" not in message
    for rate in ("59.94 fps: ", "60 fps: ", "29.97 fps: ", "30 fps: "):
        assert rate in message
    assert "give --fps" in message
    result = CliRunner().invoke(app, ["ingest", "livelink", str(path.parent), "--out", str(tmp_path / "s.zarr")])
    assert result.exit_code != 0 and "fit no frame rate" in str(result.exception)
    assert not (tmp_path / "s.zarr").exists()


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(rate=st.sampled_from([59.94, 60.0, 29.97, 30.0]), drift_ppm=st.integers(-400, 400),
       jitter=st.floats(0.0, 0.2), seed=st.integers(0, 2**16), n_dropped=st.integers(0, 6))
def test_placement_recovers_rows_drops_and_rate(rate, drift_ppm, jitter, seed, n_dropped):
    rng = np.random.default_rng(seed)
    n = 600
    frame = np.arange(n)
    kept = np.sort(np.concatenate([[0, n - 1], rng.choice(np.arange(1, n - 1), n - 2 - n_dropped, replace=False)]))
    times = (frame[kept] + rng.uniform(-jitter, jitter, len(kept))) / (rate * (1 + drift_ppm * 1e-6))
    fit = place_rows(parse_labels(ndf60_labels(3600.0, times)))
    assert fit.rate == rate and fit.n_frames == n
    assert fit.positions.tolist() == kept.tolist()
