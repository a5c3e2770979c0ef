"""Region index lists and MeshTalk soft masks: parsing, thresholds, bounds and the real files."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from fdtools.errors import FdtoolsDataWarning, FormatError
from fdtools.formats.regions import load_regions, read_mask_weights, read_region_file, read_soft_mask, write_region_file, write_soft_mask

SHARED = Path(os.environ.get("FDTOOLS_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))


def shared(*parts: str) -> Path:
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"shared data file {path} not available")
    return path


@pytest.mark.parametrize("text", ["3, 1, 7", "3,1,7", "3 1\n7\n", " 3,\t1 ,7 ,"])
def test_index_list_separators(tmp_path, text):
    path = tmp_path / "lve.txt"
    path.write_text(text)
    region = read_region_file(path, 8)
    np.testing.assert_array_equal(region.indices, [1, 3, 7])
    assert region.indices.dtype == np.int64 and region.source == "lve.txt" and region.threshold is None


def test_index_list_errors_name_the_file(tmp_path):
    path = tmp_path / "fdd.txt"
    path.write_text("0, 5, 9")
    with pytest.raises(FormatError, match=r"fdd\.txt.*outside 0\.\.8"):
        read_region_file(path, 9)
    path.write_text("0, -1")
    with pytest.raises(FormatError, match="fdd.txt"):
        read_region_file(path, 9)
    path.write_text("0, 1.5, 2")
    with pytest.raises(FormatError, match="non-integer token '1.5'"):
        read_region_file(path, 9)
    path.write_text("  \n")
    with pytest.raises(FormatError, match="no vertex index"):
        read_region_file(path, 9)


def test_duplicate_indices_warn(tmp_path):
    path = tmp_path / "lve.txt"
    path.write_text("1, 1, 2")
    with pytest.warns(FdtoolsDataWarning, match="1 duplicate"):
        region = read_region_file(path, 3)
    np.testing.assert_array_equal(region.indices, [1, 2])


def test_soft_mask_threshold_and_line_count(tmp_path):
    path = tmp_path / "weighted_mouth_mask.txt"
    write_soft_mask(path, [0.0, 0.05, 0.2, 0.6, 1.0])
    assert path.read_text().splitlines()[2] == "2.000000000000000111e-01"
    np.testing.assert_array_equal(read_soft_mask(path, 5, 0.1).indices, [2, 3, 4])
    region = read_soft_mask(path, 5, 0.5)
    np.testing.assert_array_equal(region.indices, [3, 4])
    assert region.threshold == 0.5
    with pytest.raises(FormatError, match="5 values but the mesh has 6"):
        read_mask_weights(path, 6)
    with pytest.raises(FormatError, match="no vertex has weight > 1.5"):
        read_soft_mask(path, 5, 1.5)
    path.write_text("0.1\nnan\n0.3\n")
    with pytest.raises(FormatError, match="NaN"):
        read_mask_weights(path, 3)


def test_load_regions_names_and_thresholds(tmp_path):
    write_region_file(tmp_path / "lve.txt", [4, 2], ", ")
    write_region_file(tmp_path / "fdd.txt", [0, 1], ",")
    assert (tmp_path / "lve.txt").read_text() == "2, 4"
    write_soft_mask(tmp_path / "weighted_mouth_mask.txt", [0.0, 0.2, 0.7, 0.05, 0.0, 0.0])
    write_soft_mask(tmp_path / "forehead_mask.txt", [0.45, 0.9, 0.0, 0.0, 0.0, 0.0])
    regions = load_regions(tmp_path, 6)
    assert set(regions) == {"lips", "upper_face", "lips_soft", "lips_soft_050", "upper_face_soft", "upper_face_soft_050"}
    np.testing.assert_array_equal(regions["lips"].indices, [2, 4])
    np.testing.assert_array_equal(regions["lips_soft"].indices, [1, 2])
    np.testing.assert_array_equal(regions["lips_soft_050"].indices, [2])
    np.testing.assert_array_equal(regions["upper_face_soft"].indices, [0, 1])
    np.testing.assert_array_equal(regions["upper_face_soft_050"].indices, [1])
    assert regions["upper_face_soft"].threshold == 0.4


def test_load_regions_warns_on_unknown_and_fails_when_empty(tmp_path):
    (tmp_path / "lve.txt").write_text("0")
    (tmp_path / "lips_typo.txt").write_text("1")
    with pytest.warns(FdtoolsDataWarning, match="lips_typo.txt"):
        assert set(load_regions(tmp_path, 2)) == {"lips"}
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(FileNotFoundError, match="no region files"):
        load_regions(empty, 2)
    with pytest.raises(FileNotFoundError):
        load_regions(tmp_path / "absent", 2)


@pytest.mark.parametrize(
    ("dataset", "n_vertices", "expected"),
    [("biwi", 23370, {"lve.txt": 4996, "fdd.txt": 7784}), ("vocaset", 5023, {"lve.txt": 428, "fdd.txt": 1501, "neck.txt": 368}), ("multiface", 6172, {"lve.txt": 1035, "fdd.txt": 1529})],
)
def test_real_region_files(dataset, n_vertices, expected):
    for file_name, count in expected.items():
        region = read_region_file(shared("regions", dataset, file_name), n_vertices)
        assert len(region.indices) == count
        assert region.indices.max() < n_vertices
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        regions = load_regions(shared("regions", dataset), n_vertices)
    assert len(regions["lips"].indices) == expected["lve.txt"]


def test_real_biwi_region_bounds_checked():
    # BIWI lve.txt reaches vertex 23339: a smaller mesh must be rejected, naming the file.
    with pytest.raises(FormatError, match=r"lve\.txt"):
        read_region_file(shared("regions", "biwi", "lve.txt"), 23000)


def test_real_meshtalk_masks(tmp_path):
    masks = shared("masks")
    mouth = read_mask_weights(masks / "weighted_mouth_mask.txt", 6172)
    assert (mouth > 0.5).sum() == 1035
    lve = read_region_file(shared("regions", "multiface", "lve.txt"), 6172)
    np.testing.assert_array_equal(np.flatnonzero(mouth > 0.5), lve.indices)
    assert len(read_soft_mask(masks / "weighted_mouth_mask.txt", 6172, 0.1).indices) == 1438
    assert len(read_soft_mask(masks / "forehead_mask.txt", 6172, 0.4).indices) == 656
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        regions = load_regions(masks, 6172)
    counts = {name: len(r.indices) for name, r in regions.items()}
    assert counts == {
        "lips_soft": 1438,
        "lips_soft_050": 1035,
        "upper_face_soft": 656,
        "upper_face_soft_050": 551,
        "neck_soft_050": 795,
        "eyes_soft_050": 1723,
        "eye_keypoints": 62,
    }
    with pytest.raises(FormatError, match="6172 values but the mesh has 7306"):
        read_mask_weights(masks / "forehead_mask.txt", 7306)
