"""Retarget map format v2: per-mapping ``combine: sum | max | min``, v1 maps read unchanged, and the
bundled ``facegood116-to-arkit52`` map checked row by row against FACEGOOD's own xlsx table."""

from __future__ import annotations

import re

import numpy as np
import pytest

from fdtools.retarget import check_map_document, load_map, save_map
from fdtools.rigs.arkit import ARKIT_52


def _doc(version: int, **mapping) -> dict:
    return {"format": "fdtools-retarget-map", "version": version, "name": "t",
            "source": {"channels": ["a", "b", "c"]}, "target": {"channels": ["y"]},
            "mappings": [{"target": "y", "sources": ["a", {"channel": "b", "weight": 0.5}], **mapping}]}


@pytest.mark.parametrize("rule", ["sum", "max", "min"])
def test_combine_rules_then_gain_offset_and_clamp(rule):
    rmap, problems = check_map_document(_doc(2, combine=rule, gain=2.0, offset=0.1, clamp=[-10, 0.9]))
    assert problems == [] and rmap is not None
    x = np.array([[0.2, 0.8, 5.0], [0.5, -0.4, 0.0], [0.0, 0.0, 1.0]], np.float32)
    terms = np.stack([x[:, 0], 0.5 * x[:, 1]], axis=1)
    combined = {"sum": terms.sum(1), "max": terms.max(1), "min": terms.min(1)}[rule]
    expected = np.clip(0.1 + 2.0 * combined, -10, 0.9)
    np.testing.assert_allclose(rmap.compile(["a", "b", "c"]).apply(x)[:, 0], expected, rtol=1e-6)


def test_a_missing_source_of_a_max_reads_as_zero():
    rmap, _ = check_map_document(_doc(2, combine="max"))
    compiled = rmap.compile(["b", "c"])  # "a" absent (the --missing-sources zero policy)
    assert compiled.missing == ["a"]
    x = np.array([[-1.0, 0.0], [0.6, 0.0]], np.float32)
    np.testing.assert_allclose(compiled.apply(x)[:, 0], [0.0, 0.3])


def test_versions_one_and_two_and_what_each_may_hold(tmp_path):
    assert check_map_document(_doc(1))[1] == []
    problems = check_map_document(_doc(1, combine="max"))[1]
    assert problems and "combine" in problems[0]  # v1 has no combine: the schema names the key
    problems = check_map_document(_doc(2, combine="mean"))[1]
    assert problems and "mean" in problems[0]
    assert check_map_document(_doc(3))[1] == ["map format version 3 is newer than this fdtools reads (1, 2)"]
    # written as the lowest version that holds it: v1 maps keep their bytes and digests
    sum_map, _ = check_map_document(_doc(2))
    max_map, _ = check_map_document(_doc(2, combine="max"))
    assert sum_map.version == 1 and max_map.version == 2
    for rmap in (sum_map, max_map):
        again = load_map(save_map(rmap, tmp_path / f"v{rmap.version}.yaml"))
        assert again.version == rmap.version and again.digest == rmap.digest
        assert again.mapping_for("y").combine == rmap.mapping_for("y").combine


def test_bundled_v1_maps_still_read_as_version_one():
    for name in ("arkit52-to-vrm1", "beat51-to-arkit52", "arkit52-to-livelink", "livelink-to-arkit52"):
        assert load_map(name).as_document()["version"] == 1


# ---- facegood116-to-arkit52 against FACEGOOD's table ----------------------------------------------

def _xlsx_rows(path) -> list[tuple[int, str, str | None, str]]:
    """(row, ARKit name, expression, status) of every ARKit row, read straight from the workbook."""
    openpyxl = pytest.importorskip("openpyxl")
    sheet = openpyxl.load_workbook(path, read_only=True, data_only=True).worksheets[0]
    lowered = {n.lower(): n for n in ARKIT_52}
    rows = []
    for number, cells in enumerate(sheet.iter_rows(values_only=True), start=1):
        if isinstance(cells[0], str) and cells[0].strip().lower() in lowered:
            rows.append((number, lowered[cells[0].strip().lower()], cells[2], cells[6]))
    return rows


def test_every_row_of_facegoods_table_is_in_the_map(shared_data):
    rows = _xlsx_rows(shared_data / "facegood" / "Voice2Face_blendshape2ARkit.xlsx")
    with pytest.warns(UserWarning, match="Python 2"):  # FACEGOOD wrote the file with Python 2
        names = [str(n) for n in np.load(shared_data / "facegood" / "shirley_1015_bs_name.npy", allow_pickle=False)]
    rmap = load_map("facegood116-to-arkit52")
    assert rmap.source_channels == names and rmap.target_channels == list(ARKIT_52)
    assert sorted(r[1] for r in rows) == sorted(ARKIT_52)
    valid = 0
    for number, target, expression, status in rows:
        m = rmap.mapping_for(target)
        assert f"row {number}:" in m.note
        if status.strip().lower() == "valid":
            valid += 1
            inner = re.fullmatch(r"max\((.*)\)", expression)
            controls = inner.group(1).split(",") if inner else [expression]
            assert [s for s, _ in m.sources] == controls and all(w == 1.0 for _, w in m.sources), target
            assert m.combine == ("max" if inner else "sum") and m.clamp == (0.0, 1.0) and (m.gain, m.offset) == (1.0, 0.0)
        else:
            assert status == "Invalid" and m.sources == [] and m.offset == 0.0 and m.note.startswith("held at 0"), target
    assert valid == 27
    # the map computes what the table says: jawOpen = mouth_stretch_c, mouthFunnel = max of the four funnels
    x = np.random.default_rng(0).uniform(0, 1, (9, len(names))).astype(np.float32)
    y = rmap.compile(names).apply(x)
    col = {n: i for i, n in enumerate(names)}
    np.testing.assert_array_equal(y[:, ARKIT_52.index("jawOpen")], x[:, col["mouth_stretch_c"]])
    funnels = [col[f"mouth_funnel_{s}"] for s in ("dl", "dr", "ul", "ur")]
    np.testing.assert_array_equal(y[:, ARKIT_52.index("mouthFunnel")], x[:, funnels].max(axis=1))
    assert not y[:, ARKIT_52.index("eyeBlinkLeft")].any()


def test_the_bundled_map_is_what_the_generator_writes(shared_data, tmp_path):
    pytest.importorskip("openpyxl")
    from fdtools.retarget.facegood_table import generate
    from fdtools.retarget.mapfile import bundled_maps

    out = generate(shared_data / "facegood" / "Voice2Face_blendshape2ARkit.xlsx", shared_data / "facegood" / "shirley_1015_bs_name.npy",
                   tmp_path / "facegood116-to-arkit52.yaml")
    assert out.read_text() == bundled_maps()["facegood116-to-arkit52"].read_text()
