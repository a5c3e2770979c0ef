"""The vectorised OBJ path and the general line parser agree; unusual files take the general path."""

from __future__ import annotations

import numpy as np
import pytest

from fdtools.formats import meshes


def _both(path):
    fast = meshes.read_obj(path)
    saved = meshes._read_obj_fast
    try:
        meshes._read_obj_fast = lambda text: None
        slow = meshes.read_obj(path)
    finally:
        meshes._read_obj_fast = saved
    return fast, slow


def test_fast_and_general_obj_parsers_agree(tmp_path, shared_data):
    (fv, ff), (sv, sf) = _both(shared_data / "topology" / "face_template.obj")  # real v/vt faces
    np.testing.assert_array_equal(fv, sv)
    np.testing.assert_array_equal(ff, sf)
    assert fv.shape == (6172, 3) and ff.shape == (12294, 3)


@pytest.mark.parametrize("body", ["v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3 4\n", "v 0 0 0 1 0 0\nv 1 0 0 1 0 0\nv 0 1 0 1 0 0\nf -3 -2 -1\n"])
def test_polygons_colours_and_negative_indices(tmp_path, body):
    path = tmp_path / "m.obj"
    path.write_text(body)
    assert meshes._read_obj_fast(body) is None  # not the common case
    vertices, faces = meshes.read_obj(path)
    assert vertices.shape[1] == 3 and faces.min() >= 0 and faces.max() < len(vertices)
