"""The demo's face: BIWI decimated with a kept index map, and the procedural fallback without the shared data."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from fdtools.synth.demo_face import DEMO_FACE_VERTICES, biwi_topology_file, demo_face_model, load_demo_face_map
from fdtools.synth.face_model import face_model_for

BIWI_VERTICES = 23370


def test_shipped_map_is_a_mesh_over_distinct_biwi_vertices():
    face_map = load_demo_face_map()
    ids, faces = face_map["vertex_ids"], face_map["faces"]
    assert len(ids) == DEMO_FACE_VERTICES == len(np.unique(ids))
    assert ids.min() >= 0 and ids.max() < BIWI_VERTICES
    assert faces.shape[1] == 3 and faces.min() == 0 and faces.max() == DEMO_FACE_VERTICES - 1
    assert np.array_equal(np.unique(faces), np.arange(DEMO_FACE_VERTICES))  # every kept vertex is on a triangle
    assert (faces[:, 0] != faces[:, 1]).all() and (faces[:, 1] != faces[:, 2]).all() and (faces[:, 0] != faces[:, 2]).all()


@pytest.fixture
def no_shared_data(monkeypatch, tmp_path):
    monkeypatch.setenv("FDTOOLS_SHARED_DATA", str(tmp_path / "absent"))


def test_without_shared_data_the_demo_face_is_procedural_and_the_demo_says_so(no_shared_data):
    from fdtools.demo.run import base_mesh_note

    assert demo_face_model() is None
    model, base = face_model_for("biwi", DEMO_FACE_VERTICES, BIWI_VERTICES)
    assert base == "procedural" and model.n_vertices == DEMO_FACE_VERTICES
    assert "procedural" in base_mesh_note({"format": "biwi", "base_mesh": base})
    assert base_mesh_note({"format": "biwi", "base_mesh": "real:BIWI.ply decimated to 680 vertices"}) is None


@pytest.mark.skipif(biwi_topology_file() is None, reason="needs ../shared/data/topology/BIWI.ply")
def test_demo_face_sits_on_real_biwi_vertices_with_the_biwi_lips():
    from fdtools.formats.meshes import read_mesh
    from fdtools.formats.regions import read_region_file

    topology = biwi_topology_file()
    face_map = load_demo_face_map()
    assert hashlib.sha256(topology.read_bytes()).hexdigest() == face_map["source_sha256"]
    model, base = face_model_for("biwi", DEMO_FACE_VERTICES, BIWI_VERTICES)
    assert base.startswith("real:BIWI.ply")
    full, _ = read_mesh(topology, need_faces=False)
    ids = face_map["vertex_ids"]
    np.testing.assert_array_equal(model.vertices, full[ids].astype(np.float32))
    biwi_lips = set(read_region_file(topology.parents[1] / "regions" / "biwi" / "lve.txt", BIWI_VERTICES).indices.tolist())
    assert len(model.lips) > 50 and all(int(ids[i]) in biwi_lips for i in model.lips)
    # the mouth moves and the forehead does not follow it: the jaw field is concentrated on the lower face
    jaw = np.linalg.norm(model.fields["jaw_open"], axis=1)
    assert jaw[model.lips].mean() > 5 * jaw[model.upper_face].mean()
