"""FACEGOOD-Audio2Face: the reader on synthetic and real trees, the 1015 column order, bad input."""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from fdtools.cli import app
from fdtools.errors import FormatError
from fdtools.ingest import ingest
from fdtools.rigs.facegood import FACEGOOD_1015, FACEGOOD_1119, JAW_CONTROL, facegood_channel_groups
from fdtools.store import open_store
from fdtools.synth.facegood import python2_npy_bytes
from fdtools.synth.facegood import write as synth_facegood

runner = CliRunner()
REAL_TAKES = {"1114_2_01": 3295, "1114_2_02": 3360, "1114_2_03": 3356, "1114_2_04": 3377, "1114_2_05": 3384}


def _load_release_npy(path: Path) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numpy's note on Python-2 headers
        return np.load(path, allow_pickle=False)


@pytest.fixture(scope="module")
def facegood_tree(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("facegood") / "src"
    synth_facegood(root, sentences=3, seconds=3.0, seed=1)
    return root


@pytest.fixture
def facegood_copy(facegood_tree, tmp_path) -> Path:
    return Path(shutil.copytree(facegood_tree, tmp_path / "src"))


def test_synthetic_tree_has_the_release_layout_and_python2_headers(facegood_tree):
    assert sorted(p.name for p in facegood_tree.iterdir()) == ["bs_value", "shirley_1015_bs_name.npy", "shirley_1119_bs_name.npy", "wav"]
    raw = (facegood_tree / "bs_value" / "bs_value_1114_2_01.npy").read_bytes()
    assert raw[:8] == b"\x93NUMPY\x01\x00" and b"(90L, 116L)" in raw[:80] and (10 + int.from_bytes(raw[8:10], "little")) % 16 == 0
    values = _load_release_npy(facegood_tree / "bs_value" / "bs_value_1114_2_01.npy")
    assert values.dtype == np.float64 and values.shape == (90, 116)
    names = _load_release_npy(facegood_tree / "shirley_1015_bs_name.npy")
    assert names.dtype == np.dtype("<U27") and list(names) == list(FACEGOOD_1015)


def test_python2_header_round_trips_through_numpy(tmp_path):
    array = np.arange(12, dtype=np.float64).reshape(3, 4)
    (tmp_path / "a.npy").write_bytes(python2_npy_bytes(array))
    np.testing.assert_array_equal(_load_release_npy(tmp_path / "a.npy"), array)


def test_ingest_stores_the_source_values_exactly_in_file_order(facegood_tree, tmp_path):
    report = ingest("facegood", facegood_tree, tmp_path / "s.zarr")
    ds = open_store(tmp_path / "s.zarr")["facegood"]
    assert report.n_sequences == 3 and ds.kind == "rig" and ds.fps == 30.0 and ds.subjects == ["shirley"]
    assert ds.channel_names == list(FACEGOOD_1015)
    assert set(ds.channel_groups) >= {"mouth", "upper_face", "jaw", "lips", "tongue", "teeth", "eyes", "brows"}
    assert JAW_CONTROL in ds.channel_groups["jaw"] and "eye_blink1_l" in ds.channel_groups["upper_face"]
    for name in ds.sequences:
        source = _load_release_npy(facegood_tree / "bs_value" / f"bs_value_{name}.npy")
        seq = ds.sequence(name)
        np.testing.assert_array_equal(seq.frames, source.astype(np.float32))
        assert len(seq.audio) == len(source) * 16_000 // 30


def test_names_option_overrides_the_default_order(facegood_tree, tmp_path):
    ingest("facegood", facegood_tree, tmp_path / "s.zarr", options={"names": facegood_tree / "shirley_1119_bs_name.npy"})
    assert open_store(tmp_path / "s.zarr")["facegood"].channel_names == list(FACEGOOD_1119)


def test_channel_groups_cover_every_control():
    groups = facegood_channel_groups(FACEGOOD_1015)
    assert "other" not in groups
    assert sorted(groups["mouth"] + groups["upper_face"]) == sorted(FACEGOOD_1015)
    assert {"cheek_puff_l", "tongue_u", "tooth_d_d"} <= set(groups["mouth"]) and {"cheek_raise_l", "nose_wrinkle_l"} <= set(groups["upper_face"])


def _break_missing_values(root: Path) -> Path:
    (root / "bs_value" / "bs_value_1114_2_02.npy").unlink()
    return root / "wav" / "1114_2_02.wav"


def _break_missing_wav(root: Path) -> Path:
    (root / "wav" / "1114_2_02.wav").unlink()
    return root / "bs_value" / "bs_value_1114_2_02.npy"


def _break_columns(root: Path) -> Path:
    path = root / "bs_value" / "bs_value_1114_2_02.npy"
    path.write_bytes(python2_npy_bytes(_load_release_npy(path)[:, :115]))
    return path


def _break_rows(root: Path) -> Path:
    path = root / "bs_value" / "bs_value_1114_2_02.npy"
    path.write_bytes(python2_npy_bytes(_load_release_npy(path)[:-2]))
    return path


def _break_nan(root: Path) -> Path:
    path = root / "bs_value" / "bs_value_1114_2_02.npy"
    values = _load_release_npy(path)
    values[5, 3] = np.inf
    path.write_bytes(python2_npy_bytes(values))
    return path


def _break_names(root: Path) -> Path:
    (root / "shirley_1015_bs_name.npy").unlink()
    return root / "shirley_1015_bs_name.npy"


@pytest.mark.parametrize("breaker, fragment", [
    (_break_missing_values, "has audio but no bs_value/bs_value_1114_2_02.npy"),
    (_break_missing_wav, "has animation but no wav/1114_2_02.wav"),
    (_break_columns, "115 columns but the name list has 116 names"),
    (_break_rows, "88 rows but the audio"),
    (_break_nan, "NaN/Inf control weights"),
    (_break_names, "channel name list not found"),
])  # fmt: skip
def test_bad_input_is_one_line_naming_the_file_and_nothing_is_written(facegood_copy, tmp_path, breaker, fragment):
    culprit = breaker(facegood_copy)
    with pytest.raises(FormatError, match=fragment) as caught:
        ingest("facegood", facegood_copy, tmp_path / "s.zarr")
    assert caught.value.path == str(culprit)
    result = runner.invoke(app, ["ingest", "facegood", str(facegood_copy), "--out", str(tmp_path / "cli.zarr")])
    assert result.exit_code != 0 and fragment in str(result.exception or result.output)
    for store in ("s.zarr", "cli.zarr"):
        assert not (tmp_path / store).exists() or "facegood" not in open_store(tmp_path / store).datasets


# -- the real release ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def real_store(tmp_path_factory) -> Path:
    from tests.conftest import shared_data_dir

    root = shared_data_dir() / "facegood"
    if not root.is_dir():
        pytest.skip(f"{root} not present")
    store = tmp_path_factory.mktemp("facegood-real") / "s.zarr"
    ingest("facegood", root, store)
    return store


def test_real_takes_ingest_exactly(real_store, shared_data):
    ds = open_store(real_store)["facegood"]
    assert ds.sequences == sorted(REAL_TAKES) and ds.channel_names == list(FACEGOOD_1015)
    for name, n_frames in REAL_TAKES.items():
        source = _load_release_npy(shared_data / "facegood" / "bs_value" / f"bs_value_{name}.npy")
        seq = ds.sequence(name)
        assert seq.frames.shape == (n_frames, 116)
        np.testing.assert_array_equal(seq.frames, source.astype(np.float32))


def _mirror_pairs(names: list[str]) -> list[tuple[int, int]]:
    index = {n: i for i, n in enumerate(names)}
    return [(i, index[n[:-2] + "_r"]) for n, i in index.items() if n.endswith("_l") and n[:-2] + "_r" in index]


def test_real_columns_follow_the_1015_list_not_1119(real_store, shared_data):
    """Under the right order the moving controls are equal left/right pairs and the jaw follows loudness."""
    frames = open_store(real_store)["facegood"].sequence("1114_2_01").frames
    seq_audio = open_store(real_store)["facegood"].sequence("1114_2_01").audio

    def pair_agreement(names: list[str]) -> float:
        moving = [(a, b) for a, b in _mirror_pairs(names) if frames[:, a].std() > 0.01 or frames[:, b].std() > 0.01]
        with np.errstate(invalid="ignore", divide="ignore"):  # a still partner has no correlation: not a pair
            return float(np.mean([np.corrcoef(frames[:, a], frames[:, b])[0, 1] > 0.99 for a, b in moving]))

    assert pair_agreement(list(FACEGOOD_1015)) == 1.0
    assert pair_agreement(list(FACEGOOD_1119)) < 0.5
    hop = 16_000 // 30
    rms = np.sqrt(np.mean(seq_audio[: len(frames) * hop].reshape(len(frames), hop) ** 2, axis=1))
    loudness = np.log(rms + 1e-4)
    jaw = frames[:, list(FACEGOOD_1015).index(JAW_CONTROL)]
    assert np.corrcoef(loudness, jaw)[0, 1] > 0.4
