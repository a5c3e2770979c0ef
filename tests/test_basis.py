"""Blendshape bases: readers (npz, OBJ/PLY folder, glTF, USD, store), rig -> mesh, the solve, bad input,
and the closed loop on the real Live Link Face take over the real ICT head."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from fdtools.basis import BlendshapeBasis, BlendshapeSolver, SolveOptions, bind_channels, box_qp, read_basis, smooth_box_qp, write_basis_dataset
from fdtools.cli import app
from fdtools.errors import ConfigError, FdtoolsDataWarning, FormatError
from fdtools.formats.meshes import write_obj, write_ply

SHAPES = ("eyeBlink_L", "eyeBlink_R", "jawOpen", "mouthSmile_L", "mouthSmile_R", "browInnerUp_L", "browInnerUp_R")


def toy_basis(n_vertices: int = 40, seed: int = 0) -> BlendshapeBasis:
    rng = np.random.default_rng(seed)
    neutral = rng.normal(size=(n_vertices, 3)).astype(np.float32)
    deltas = np.zeros((len(SHAPES), n_vertices, 3), np.float32)
    for s in range(len(SHAPES)):  # each shape moves its own patch plus a shared one: overlapping, independent
        idx = rng.choice(n_vertices, size=n_vertices // 3, replace=False)
        deltas[s, idx] = rng.normal(scale=0.2, size=(len(idx), 3))
    faces = np.array([[i, i + 1, i + 2] for i in range(n_vertices - 2)], np.int64)
    return BlendshapeBasis(neutral, SHAPES, deltas, faces, source="toy")


def same_basis(a: BlendshapeBasis, b: BlendshapeBasis, atol: float = 1e-6) -> None:
    assert a.names == b.names
    np.testing.assert_allclose(a.neutral, b.neutral, atol=atol)
    np.testing.assert_allclose(a.deltas, b.deltas, atol=atol)


# ---- readers ---------------------------------------------------------------------------------

def test_npz_folder_obj_folder_and_store_read_the_same_basis(tmp_path):
    basis = toy_basis()
    npz_dir = tmp_path / "npz"
    write_npz_basis(npz_dir, basis, neutral="neutral_mesh.obj", compressed=True)
    from_npz = read_basis(npz_dir)
    same_basis(basis, from_npz)
    assert np.array_equal(from_npz.faces, basis.faces)

    obj_dir = tmp_path / "objs"
    obj_dir.mkdir()
    write_ply(obj_dir / "Neutral.ply", basis.neutral, basis.faces)
    for name, delta in zip(basis.names, basis.deltas):
        write_obj(obj_dir / f"{name}.obj", basis.neutral + delta, basis.faces)
    from_objs = read_basis(obj_dir)
    order = [from_objs.names.index(n) for n in basis.names]  # the folder reads shapes in file order
    same_basis(basis, from_objs.subset([from_objs.names[i] for i in order]), atol=1e-5)

    write_basis_dataset(from_npz, tmp_path / "b.zarr", "toy")
    from_store = read_basis(tmp_path / "b.zarr")
    same_basis(from_npz, from_store)
    assert read_basis(tmp_path / "b.zarr" / "toy").names == basis.names


def test_gltf_and_usd_bases(tmp_path):
    pygltflib = pytest.importorskip("pygltflib")
    basis = toy_basis()
    from fdtools.export.gltf import ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, FLOAT, UINT32, _Builder

    b = _Builder(pygltflib)
    position = b.add(basis.neutral, "VEC3", FLOAT, target=ARRAY_BUFFER, bounds=True)
    indices = b.add(basis.faces.reshape(-1), "SCALAR", UINT32, target=ELEMENT_ARRAY_BUFFER)
    targets = [pygltflib.Attributes(POSITION=b.add(d, "VEC3", FLOAT, target=ARRAY_BUFFER, bounds=True)) for d in basis.deltas]
    doc = pygltflib.GLTF2(
        scene=0, scenes=[pygltflib.Scene(nodes=[0])], nodes=[pygltflib.Node(mesh=0)],
        meshes=[pygltflib.Mesh(primitives=[pygltflib.Primitive(attributes=pygltflib.Attributes(POSITION=position), indices=indices, targets=targets)],
                               extras={"targetNames": list(basis.names)})],
        accessors=b.accessors, bufferViews=b.views, buffers=[pygltflib.Buffer(byteLength=len(b.blob))])
    doc.set_binary_blob(bytes(b.blob))
    doc.save_binary(str(tmp_path / "rig.glb"))
    from_gltf = read_basis(tmp_path / "rig.glb")
    same_basis(basis, from_gltf)
    assert np.array_equal(from_gltf.faces, basis.faces)

    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom, UsdSkel, Vt

    stage = Usd.Stage.CreateNew(str(tmp_path / "rig.usda"))
    mesh = UsdGeom.Mesh.Define(stage, "/Root/Face")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(basis.neutral))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(basis.faces), 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(basis.faces.reshape(-1).astype(np.int32)))
    for name, delta in zip(basis.names, basis.deltas):
        idx = np.nonzero(np.abs(delta).max(1) > 0)[0]
        shape = UsdSkel.BlendShape.Define(stage, f"/Root/Face/{name}")
        shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(delta[idx])))
        shape.CreatePointIndicesAttr(Vt.IntArray.FromNumpy(idx.astype(np.int32)))
    stage.GetRootLayer().Save()
    same_basis(basis, read_basis(tmp_path / "rig.usda"))


def test_real_ict_head_reads_as_it_is(shared_data):
    basis = read_basis(shared_data / "ictface")
    assert basis.n_vertices == 26719 and basis.n_shapes == 55 and basis.names[:2] == ("browDown_L", "browDown_R")
    assert basis.faces.shape == (52220, 3)  # 25836 quads split in two + 548 triangles
    assert float(np.abs(basis.deltas[basis.names.index("jawOpen")]).max()) == pytest.approx(3.5, abs=0.2)  # PROVENANCE: up to 3.5
    binding = bind_channels(["eyeBlinkLeft", "browInnerUp", "jawOpen", "headYaw"], basis)
    bound = binding.as_dict()["bound"]
    assert bound["eyeBlink_L"] == "eyeBlinkLeft" and bound["browInnerUp_L"] == bound["browInnerUp_R"] == "browInnerUp"
    assert binding.unused_channels == ["headYaw"] and "eyeBlink_R" in binding.unbound_shapes
    mouth, upper = basis.region("mouth"), basis.region("upper_face")
    assert 0 < len(mouth) < basis.n_vertices and 0 < len(upper) < basis.n_vertices


# ---- bad input -------------------------------------------------------------------------------

def test_bad_bases_fail_with_one_line_naming_the_file(tmp_path):
    basis = toy_basis()
    folder = tmp_path / "objs"
    folder.mkdir()
    write_obj(folder / "neutral.obj", basis.neutral, basis.faces)
    write_obj(folder / "jawOpen.obj", basis.neutral[:-1], None)
    with pytest.raises(FormatError, match=r"jawOpen\.obj: 39 vertices, but the neutral neutral\.obj has 40"):
        read_basis(folder)
    np.savez(tmp_path / "d.npz", names=np.array(["jawOpen"]), **{"jawOpen/index": np.array([40]), "jawOpen/delta": np.zeros((1, 3))})
    write_obj(tmp_path / "neutral.obj", basis.neutral, basis.faces)
    with pytest.raises(FormatError, match=r"d\.npz: shape 'jawOpen': vertex index 40 outside the 40-vertex neutral"):
        read_basis(tmp_path / "d.npz")
    with pytest.raises(ConfigError, match="no channel name matches a shape"):
        bind_channels(["happy", "sad"], basis)
    runner = CliRunner()
    result = runner.invoke(app, ["retarget", "mesh", str(tmp_path / "none.zarr"), "--basis", str(folder), "--out", str(tmp_path / "o.zarr")])
    assert result.exit_code != 0 and isinstance(result.exception, FormatError) and "jawOpen.obj: 39 vertices" in str(result.exception)


def test_solve_rejects_bad_options_and_other_topologies(tmp_path):
    basis = toy_basis()
    for bad in (dict(l2=float("nan")), dict(smooth=-1.0), dict(l1=float("inf"))):
        with pytest.raises(ConfigError, match="must be a finite number"):
            BlendshapeSolver(basis, list(basis.names), options=SolveOptions(**bad))
    with pytest.raises(ConfigError, match="no longer convex"):
        BlendshapeSolver(basis, ["mouthSmileLeft", "mouthSmileRight", "jawOpen"], options=SolveOptions(exclusive=1e5, exclusive_pairs=(("mouthSmileLeft", "mouthSmileRight"),)))
    from fdtools.retarget.basis import check_topology

    class Other:
        n_vertices, faces = 39, None

    with pytest.raises(ConfigError, match="another topology: 39 vertices, basis toy has 40"):
        check_topology(Other(), basis, "x.zarr/meshes")


# ---- the solver ------------------------------------------------------------------------------

def random_problem(seed: int, t: int = 40, c: int = 7):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(30, c))
    gram = a.T @ a + 0.05 * np.eye(c)
    truth = np.clip(rng.normal(0.4, 0.6, size=(t, c)), -0.5, 1.5)  # many outside the box: active bounds
    return gram, truth @ gram, a


def test_box_qp_meets_kkt_and_matches_scipy_bvls():
    from scipy.optimize import lsq_linear

    for seed in range(5):
        gram, rhs, _ = random_problem(seed)
        w, _, pending = box_qp(gram, rhs)
        assert not len(pending)
        chol = np.linalg.cholesky(gram)  # 1/2 w'Gw - b'w = 1/2 |L'w - L^-1 b|^2 + const
        for t in range(len(rhs)):
            ref = lsq_linear(chol.T, np.linalg.solve(chol, rhs[t]), bounds=(0, 1), method="bvls", tol=1e-12).x
            np.testing.assert_allclose(w[t], ref, atol=1e-7)
        grad = w @ gram - rhs
        assert (grad[w <= 0] >= -1e-8).all() and (grad[w >= 1] <= 1e-8).all()
        free = (w > 0) & (w < 1)
        assert np.abs(grad[free]).max(initial=0) < 1e-8


def test_smooth_solve_matches_a_generic_bounded_minimiser():
    from scipy.optimize import minimize

    gram, rhs, _ = random_problem(7, t=25, c=5)
    smooth = 2.0
    start, _, _ = box_qp(gram, rhs)
    w, iterations = smooth_box_qp(gram, rhs, smooth, start, tol=1e-9)

    def objective(x):
        x = x.reshape(rhs.shape)
        d = np.diff(x, axis=0)
        value = 0.5 * np.einsum("tc,cd,td->", x, gram, x) - (rhs * x).sum() + 0.5 * smooth * (d * d).sum()
        grad = x @ gram - rhs
        grad[1:] += smooth * d
        grad[:-1] -= smooth * d
        return value, grad.reshape(-1)

    ref = minimize(objective, start.reshape(-1), jac=True, method="L-BFGS-B", bounds=[(0, 1)] * start.size,
                   options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 20000}).x.reshape(rhs.shape)
    assert np.abs(w - ref).max() < 1e-5 and 1 < iterations < 5000
    assert np.abs(np.diff(w, axis=0)).sum() < np.abs(np.diff(start, axis=0)).sum()  # smoother than the per-frame solve


def test_symmetry_and_l1_pull_weights_as_documented():
    basis = toy_basis()
    channels = ["eyeBlinkLeft", "eyeBlinkRight", "jawOpen"]
    solver = BlendshapeSolver(basis, channels)
    w = np.array([[0.9, 0.1, 0.5]], np.float32)
    frames = basis.evaluate(solver.binding.shape_weights(w)).reshape(1, -1)
    exact, _ = solver.solve_frames(frames)
    np.testing.assert_allclose(exact, w, atol=1e-5)
    tied, _ = BlendshapeSolver(basis, channels, options=SolveOptions(symmetry=100.0)).solve_frames(frames)
    assert abs(tied[0, 0] - tied[0, 1]) < 0.1 * abs(w[0, 0] - w[0, 1])
    sparse, _ = BlendshapeSolver(basis, channels, options=SolveOptions(l1=0.05)).solve_frames(frames)
    assert (sparse <= exact + 1e-6).all() and sparse.sum() < exact.sum()
    pair = (("eyeBlinkLeft", "eyeBlinkRight"),)
    apart, _ = BlendshapeSolver(basis, channels, options=SolveOptions(exclusive=0.2, exclusive_pairs=pair)).solve_frames(frames)
    assert apart[0, 0] * apart[0, 1] < 0.5 * exact[0, 0] * exact[0, 1]  # the pair is pushed not to be active together


# ---- rig -> mesh -> rig on the real capture and head ----------------------------------------------

def test_real_live_link_take_on_the_ict_head_solves_back(tmp_path, shared_data):
    """The real BEAT Live Link Face take (400 rows around its first dropped row) -> retarget mesh on ICT -> retarget solve."""
    from fdtools.ingest import ingest
    from fdtools.store.reader import open_store

    take = tmp_path / "take"
    take.mkdir()
    lines = (shared_data / "livelinkface" / "S07-001.csv").read_text().splitlines(keepends=True)
    (take / "S07-001.csv").write_text("".join(lines[:1] + lines[301:701]))  # the capture drops a row near frame 526
    with pytest.warns(FdtoolsDataWarning, match="filled"):
        ingest("livelink", take, tmp_path / "llf.zarr", name="llf")
    ict = str(shared_data / "ictface")
    runner = CliRunner()
    result = runner.invoke(app, ["retarget", "mesh", str(tmp_path / "llf.zarr"), "--basis", ict, "--out", str(tmp_path / "mesh.zarr"), "--json"])
    assert result.exit_code == 0, result.output
    meshes = open_store(tmp_path / "mesh.zarr")["llf"]
    assert meshes.kind == "vertex" and meshes.n_vertices == 26719 and meshes.faces.shape == (52220, 3)
    result = runner.invoke(app, ["retarget", "solve", str(tmp_path / "mesh.zarr"), "--basis", ict, "--out", str(tmp_path / "rig.zarr"),
                                 "--channels", "arkit52", "--json"])
    assert result.exit_code == 0, result.output
    original, solved = open_store(tmp_path / "llf.zarr")["llf"], open_store(tmp_path / "rig.zarr")["llf"]
    assert solved.channel_names == original.channel_names[:52]
    assert solved.attrs["extra"]["basis"]["sha256"] == meshes.attrs["extra"]["basis"]["sha256"]
    x = original.sequence("S07-001").frames[:, :52]
    y = solved.sequence("S07-001").frames
    active = [i for i, n in enumerate(solved.channel_names) if n != "tongueOut"]  # ICT has no tongue shape
    error = np.abs(x - y)[:, active]
    assert error.max() < 1e-5, dict(zip(np.array(solved.channel_names)[active], error.max(0)))
    assert np.abs(y[:, solved.channel_names.index("tongueOut")]).max() == 0
    from fdtools.store.validate import validate_store

    # the two rows the take dropped stay marked as filled through mesh and solve
    filled = [int((d.sequence("S07-001").valid == 0).sum()) for d in (original, meshes, solved)]
    assert filled[0] > 0 and filled == [filled[0]] * 3
    assert validate_store(tmp_path / "mesh.zarr") == [] and validate_store(tmp_path / "rig.zarr") == []


def test_solve_degrades_gracefully_with_vertex_noise(shared_data):
    from fdtools.retarget.namesets import get_name_set

    basis = read_basis(shared_data / "ictface")
    names = list(get_name_set("arkit52").names)
    solver = BlendshapeSolver(basis, names)
    rng = np.random.default_rng(0)
    truth = np.clip(rng.normal(0.2, 0.3, size=(60, len(names))), 0, 1).astype(np.float32)
    truth[:, ~solver.observable] = 0
    clean = basis.evaluate(solver.binding.shape_weights(truth)).reshape(len(truth), -1)
    errors = []
    for sd in (0.0, 0.001, 0.01):  # cm: the head spans ~25 cm
        noisy = clean + rng.normal(0, sd, clean.shape).astype(np.float32)
        w, report = solver.solve_frames(noisy)
        errors.append(np.abs(w - truth)[:, solver.observable].mean())
        assert report.unconverged_frames == 0
    assert errors[0] < 1e-6 and errors[0] < errors[1] < errors[2] < 0.01


# ---- ARKit data on a head: render -----------------------------------------------------------------

def write_npz_basis(folder, basis: BlendshapeBasis, neutral: str = "neutral.obj", compressed: bool = False) -> None:
    """``basis`` as the ICT layout: a neutral OBJ beside an npz of sparse deltas (``<name>/index``, ``<name>/delta``)."""
    folder.mkdir()
    write_obj(folder / neutral, basis.neutral, basis.faces)
    arrays = {"names": np.array(basis.names)}
    for name, delta in zip(basis.names, basis.deltas):
        idx = np.nonzero(np.abs(delta).max(1) > 0)[0]
        arrays[f"{name}/index"], arrays[f"{name}/delta"] = idx.astype(np.int32), delta[idx]
    (np.savez_compressed if compressed else np.savez)(folder / "deltas.npz", **arrays)


def test_render_poses_rig_data_on_the_basis_head_else_the_schematic(tmp_path, monkeypatch):
    import json

    from tests.store_factory import rig_description, write_toy

    from fdtools.render.preview import HEAD_SIZE, PROXY_SIZE

    write_toy(tmp_path / "rig.zarr", "toy", rig_description(("jawOpen", "mouthClose", "eyeBlinkLeft", "eyeBlinkRight")), n=1)
    write_npz_basis(tmp_path / "head", toy_basis(n_vertices=300))
    name = "F1_e01"
    runner = CliRunner()
    result = runner.invoke(app, ["render", str(tmp_path / "rig.zarr"), "--sequence", name, "--out", str(tmp_path / "a.mp4"),
                                 "--seconds", "0.2", "--basis", str(tmp_path / "head"), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["head"].endswith("deltas.npz") and summary["height"] % 2 == 0 and summary["height"] > HEAD_SIZE
    monkeypatch.setenv("FDTOOLS_SHARED_DATA", str(tmp_path / "nowhere"))  # no default head at hand
    monkeypatch.delenv("FDTOOLS_BASIS", raising=False)
    result = runner.invoke(app, ["render", str(tmp_path / "rig.zarr"), "--sequence", name, "--out", str(tmp_path / "b.mp4"), "--seconds", "0.2", "--json"])
    assert result.exit_code == 0, result.output
    fallback = json.loads(result.stdout)
    assert fallback["head"] is None and fallback["height"] == summary["height"] - HEAD_SIZE + PROXY_SIZE  # the schematic face
    result = runner.invoke(app, ["render", str(tmp_path / "rig.zarr"), "--sequence", name, "--out", str(tmp_path / "c.mp4"), "--seconds", "0.2",
                                 "--basis", str(tmp_path / "head"), "--no-head", "--json"])
    assert json.loads(result.stdout)["head"] is None


# ---- export: the basis mesh the animation drives -------------------------------------------------

def test_export_gltf_and_usd_carry_the_basis_mesh_driven_by_name(tmp_path):
    pytest.importorskip("pygltflib")
    pytest.importorskip("pxr")
    from tests.store_factory import rig_description, write_toy

    from fdtools.basis.readers import _accessor
    from fdtools.export import export_dataset
    from fdtools.retarget.rigfiles import read_gltf
    from fdtools.store.reader import open_store

    names = ("jawOpen", "eyeBlinkLeft", "browInnerUp", "tongueOut")
    seqs = write_toy(tmp_path / "rig.zarr", "toy", rig_description(names), n=1)
    basis = toy_basis()
    write_npz_basis(tmp_path / "head", basis)
    ds = open_store(tmp_path / "rig.zarr")["toy"]
    report = export_dataset(ds, "glb", tmp_path / "out", options={"basis": tmp_path / "head"})
    assert any("held at 0" in n and "eyeBlink_R" in n for n in report["notes"]) and any("tongueOut" in n for n in report["notes"])
    glb = tmp_path / "out" / f"{seqs[0].name}.glb"
    same_basis(basis, read_basis(glb))
    doc = read_gltf(glb)
    blob = doc.binary_blob()
    sampler = doc.animations[0].samplers[0]
    weights = _accessor(glb, doc, blob, sampler.output).reshape(seqs[0].frames.shape[0], len(SHAPES))
    frames = seqs[0].frames
    expect = {"jawOpen": frames[:, 0], "eyeBlink_L": frames[:, 1], "browInnerUp_L": frames[:, 2], "browInnerUp_R": frames[:, 2],
              "eyeBlink_R": 0 * frames[:, 0]}
    for shape, column in expect.items():
        np.testing.assert_array_equal(weights[:, SHAPES.index(shape)], column)

    export_dataset(ds, "usd", tmp_path / "usd", options={"basis": tmp_path / "head"})
    usda = tmp_path / "usd" / f"{seqs[0].name}.usda"
    same_basis(basis, read_basis(usda))
    from pxr import Usd, UsdSkel

    stage = Usd.Stage.Open(str(usda))
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Root/Skeleton/Animation"))
    assert list(anim.GetBlendShapesAttr().Get()) == list(SHAPES)
    np.testing.assert_allclose(np.asarray(anim.GetBlendShapeWeightsAttr().Get(3.0))[SHAPES.index("browInnerUp_R")], frames[3, 2])
    with pytest.raises(ConfigError, match="--basis exports rig data as gltf, glb or usd"):
        export_dataset(ds, "livelink", tmp_path / "x", options={"basis": tmp_path / "head"})


# ---- ARKit data on a head: view -------------------------------------------------------------------

def test_viewer_serves_rig_data_posed_on_the_head(tmp_path):
    import json
    import urllib.request

    from tests.store_factory import rig_description, write_toy

    from fdtools.view.server import start_viewer

    seqs = write_toy(tmp_path / "rig.zarr", "toy", rig_description(), n=1)
    basis = toy_basis()
    write_npz_basis(tmp_path / "head", basis)
    server, _ = start_viewer([tmp_path / "rig.zarr"], basis=tmp_path / "head")
    try:
        get = lambda path: urllib.request.urlopen(server.url.rstrip("/") + path).read()  # noqa: E731
        catalog = json.loads(get("/api/catalog"))
        head = catalog["stores"][0]["datasets"][0]["head"]
        assert head["n_vertices"] == basis.n_vertices and head["source"].endswith("deltas.npz")
        faces = np.frombuffer(get("/api/head/faces?store=0&dataset=toy"), "<u4").reshape(-1, 3)
        assert np.array_equal(faces, basis.faces)
        body = get(f"/api/head/frames?store=0&dataset=toy&sequence={seqs[0].name}&start=2&stop=5")
        vertices = np.frombuffer(body, "<f4").reshape(3, basis.n_vertices, 3)
        binding = bind_channels(list(rig_description().channel_names), basis)
        np.testing.assert_allclose(vertices, basis.evaluate(binding.shape_weights(seqs[0].frames[2:5])), atol=1e-5)
    finally:
        server.shutdown()
        server.server_close()
    server, _ = start_viewer([tmp_path / "rig.zarr"], basis=tmp_path / "head", head=False)
    try:
        catalog = json.loads(urllib.request.urlopen(server.url.rstrip("/") + "/api/catalog").read())
        assert catalog["stores"][0]["datasets"][0]["head"] is None
    finally:
        server.shutdown()
        server.server_close()


def test_basis_store_and_solve_against_each_subjects_template(tmp_path):
    """Another identity of the basis's topology: offsets from its own template give back its weights."""
    from fdtools.formats.base import DatasetDescription, SourceSequence
    from fdtools.store.reader import open_store
    from fdtools.store.writer import DatasetWriter

    basis = toy_basis()
    write_npz_basis(tmp_path / "head", basis)
    runner = CliRunner()
    result = runner.invoke(app, ["retarget", "basis", str(tmp_path / "head"), "--out", str(tmp_path / "bases.zarr"), "--json"])
    assert result.exit_code == 0, result.output
    rng = np.random.default_rng(3)
    other = basis.neutral + rng.normal(scale=0.05, size=basis.neutral.shape).astype(np.float32)
    channels = ["eyeBlinkLeft", "eyeBlinkRight", "jawOpen", "mouthSmileLeft", "mouthSmileRight", "browInnerUp"]
    binding = bind_channels(channels, basis)
    truth = rng.uniform(0, 1, size=(30, len(channels))).astype(np.float32)
    frames = (binding.shape_weights(truth) @ basis.deltas.reshape(basis.n_shapes, -1) + other.reshape(-1)).astype(np.float32)
    desc = DatasetDescription(kind="vertex", fps=30.0, units="unknown", source_format="test", n_vertices=basis.n_vertices, faces=basis.faces,
                              templates={"P1": other})
    with DatasetWriter(tmp_path / "m.zarr", "meshes", desc, provenance={"command": "test"}) as writer:
        writer.add(SourceSequence(name="P1_a", subject="P1", frames=frames, fps=30.0, source_file="a", source_sha256="0" * 64))
    stored = str(tmp_path / "bases.zarr")
    for neutral, close in (("template", True), ("basis", False)):
        out = tmp_path / f"{neutral}.zarr"
        result = runner.invoke(app, ["retarget", "solve", str(tmp_path / "m.zarr"), "--basis", stored, "--out", str(out), "--neutral", neutral])
        assert result.exit_code == 0, result.output
        solved = open_store(out)["meshes"]
        assert solved.channel_names == channels and solved.attrs["extra"]["basis"]["source"].endswith("bases.zarr/basis")
        error = np.abs(solved.sequence("P1_a").frames - truth).max()
        assert (error < 1e-4) == close, (neutral, error)
    write_npz_basis(tmp_path / "other", toy_basis(n_vertices=41))
    result = runner.invoke(app, ["retarget", "solve", str(tmp_path / "m.zarr"), "--basis", str(tmp_path / "other"), "--out", str(tmp_path / "x.zarr")])
    assert isinstance(result.exception, ConfigError) and "another topology: 40 vertices" in str(result.exception)
    assert not (tmp_path / "x.zarr").exists()  # nothing half-written


def test_mesh_dataset_reads_as_any_vertex_dataset(tmp_path):
    """retarget mesh output: the evaluated frames, the basis as template, OBJ export with the basis's faces, render."""
    from tests.store_factory import rig_description, write_toy

    from fdtools.export import export_dataset
    from fdtools.formats.meshes import read_mesh
    from fdtools.store.reader import open_store

    seqs = write_toy(tmp_path / "rig.zarr", "toy", rig_description(("jawOpen", "eyeBlinkLeft", "browInnerUp", "mouthSmileLeft")), n=1)
    basis = toy_basis()
    write_npz_basis(tmp_path / "head", basis)
    runner = CliRunner()
    result = runner.invoke(app, ["retarget", "mesh", str(tmp_path / "rig.zarr"), "--basis", str(tmp_path / "head"), "--out", str(tmp_path / "m.zarr")])
    assert result.exit_code == 0, result.output
    ds = open_store(tmp_path / "m.zarr")["toy"]
    seq = ds.sequence(seqs[0].name)
    binding = bind_channels(list(rig_description(("jawOpen", "eyeBlinkLeft", "browInnerUp", "mouthSmileLeft")).channel_names), basis)
    np.testing.assert_allclose(seq.vertices, basis.evaluate(binding.shape_weights(seqs[0].frames)), atol=1e-5)
    assert np.array_equal(seq.template, basis.neutral) and ds.attrs["extra"]["basis"]["shapes"] == list(basis.names)
    export_dataset(ds, "obj", tmp_path / "objs")
    vertices, faces = read_mesh(sorted((tmp_path / "objs" / seqs[0].name).glob("frame_*.obj"))[3])
    np.testing.assert_allclose(vertices, seq.vertices[3], atol=1e-5)
    assert np.array_equal(faces, basis.faces)
    result = runner.invoke(app, ["render", str(tmp_path / "m.zarr"), "--sequence", seqs[0].name, "--out", str(tmp_path / "m.mp4"), "--seconds", "0.1"])
    assert result.exit_code == 0, result.output
