"""USD export checked in usd-core itself: its validators (UsdValidation) find no error, and UsdSkel
evaluates the bound blend-shape mesh to the store's frames on the rig (rig data) or reads the
time-sampled points and extents back (vertex data)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from fdtools.basis import bind_channels, read_basis
from fdtools.basis.storage import basis_reference
from fdtools.cli import app
from fdtools.errors import ConfigError, FdtoolsError
from fdtools.export import export_dataset
from fdtools.formats.meshes import write_obj
from fdtools.store.reader import open_store
from tests.store_factory import rig_description, vertex_description, write_toy
from tests.test_basis import SHAPES, toy_basis, write_npz_basis

pxr = pytest.importorskip("pxr")
from pxr import Usd, UsdGeom, UsdSkel, UsdValidation, Vt  # noqa: E402

CHANNELS = ("jawOpen", "eyeBlinkLeft", "browInnerUp", "tongueOut")


def validation_errors(stage) -> list[str]:
    """Every error usd-core's registered validators (the usdchecker rules of this version) report."""
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    return [e.GetErrorAsString() for e in errors if e.GetType() == UsdValidation.ValidationErrorType.Error]


def skinned_points(stage, time: float) -> np.ndarray:
    """The points UsdSkel poses /Root/Face at ``time``: animation weights -> blend shapes -> skinning."""
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath("/Root"))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    (binding,) = cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)
    skel_query = cache.GetSkelQuery(binding.GetSkeleton())
    (target,) = binding.GetSkinningTargets()
    assert target.GetPrim().GetPath() == "/Root/Face" and target.HasBlendShapes()
    weights = target.GetBlendShapeMapper().Remap(skel_query.GetAnimQuery().ComputeBlendShapeWeights(time))
    shapes = UsdSkel.BlendShapeQuery(UsdSkel.BindingAPI(target.GetPrim()))
    sub_weights, shape_index, sub_index = shapes.ComputeSubShapeWeights(weights)
    points = Vt.Vec3fArray(UsdGeom.Mesh(target.GetPrim()).GetPointsAttr().Get(time))
    assert shapes.ComputeDeformedPoints(sub_weights, shape_index, sub_index, shapes.ComputeBlendShapePointIndices(),
                                        shapes.ComputeSubShapePointOffsets(), points)
    assert target.ComputeSkinnedPoints(skel_query.ComputeSkinningTransforms(time), points, time)
    return np.array(points)


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    folder = tmp_path_factory.mktemp("usdrig")
    write_toy(folder / "rig.zarr", "toy", rig_description(CHANNELS), n=1)
    ds = open_store(folder / "rig.zarr")["toy"]
    return folder, ds, ds.sequence(ds.sequences[0])


def expected_points(basis, ds, seq) -> np.ndarray:
    return basis.evaluate(bind_channels(ds.channel_names, basis).shape_weights(seq.frames))


def write_obj_folder_rig(folder, basis) -> None:
    folder.mkdir()
    write_obj(folder / "neutral.obj", basis.neutral, basis.faces)
    for name, delta in zip(basis.names, basis.deltas):
        write_obj(folder / f"{name}.obj", basis.neutral + delta, basis.faces)


def write_usd_mesh_rig(path, basis) -> None:
    """A USD rig as a DCC tool writes one: a Mesh with dense BlendShape children (no pointIndices), no animation."""
    stage = Usd.Stage.CreateNew(str(path))
    mesh = UsdGeom.Mesh.Define(stage, "/Head/Face")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(basis.neutral))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(basis.faces), 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(basis.faces.reshape(-1).astype(np.int32)))
    targets = []
    for name, delta in zip(basis.names, basis.deltas):
        shape = UsdSkel.BlendShape.Define(stage, f"/Head/Face/{name}")
        shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(delta))
        targets.append(shape.GetPath())
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateBlendShapesAttr(list(basis.names))
    binding.CreateBlendShapeTargetsRel().SetTargets(targets)
    stage.GetRootLayer().Save()


@pytest.mark.parametrize("layout", ["npz", "obj-folder", "glb", "usd"])
def test_rig_stage_on_a_model_validates_and_usdskel_poses_the_store_frames(rig, tmp_path, layout):
    folder, ds, seq = rig
    basis = toy_basis()
    if layout == "npz":
        model = tmp_path / "head"
        write_npz_basis(model, basis)
    elif layout == "obj-folder":
        model = tmp_path / "shapes"
        write_obj_folder_rig(model, basis)
    elif layout == "glb":
        pytest.importorskip("pygltflib")
        write_npz_basis(tmp_path / "head", basis)
        export_dataset(ds, "glb", tmp_path / "glb", options={"basis": tmp_path / "head"})
        model = tmp_path / "glb" / f"{seq.name}.glb"
    else:
        model = tmp_path / "rig.usda"
        write_usd_mesh_rig(model, basis)
    report = export_dataset(ds, "usd", tmp_path / "out", options={"model": model})
    assert any("held at 0" in n and "eyeBlink_R" in n for n in report["notes"])  # no channel of that name
    stage = Usd.Stage.Open(str(tmp_path / "out" / f"{seq.name}.usda"))
    assert validation_errors(stage) == []
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y and stage.GetDefaultPrim().GetPath() == "/Root"
    assert stage.HasAuthoredMetadata("metersPerUnit")
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode(), stage.GetTimeCodesPerSecond()) == (0, seq.n_frames - 1, ds.fps)
    expect = expected_points(basis, ds, seq)
    for k in (0, seq.n_frames // 2, seq.n_frames - 1):
        np.testing.assert_allclose(skinned_points(stage, k), expect[k], atol=1e-5)
    assert np.abs(expect[1] - basis.neutral).max() > 0.05  # the frames really move the mesh


def test_ict_head_from_the_cli_is_bound_and_posed_like_the_store(rig, tmp_path, shared_data):
    ict = shared_data / "ictface"
    if not (ict / "expression_deltas.npz").is_file():
        pytest.skip("ICT head not in the shared data")
    folder, ds, seq = rig
    result = CliRunner().invoke(app, ["export", str(folder / "rig.zarr"), "--format", "usd", "--model", str(ict),
                                      "--out", str(tmp_path / "out"), "--json"])
    assert result.exit_code == 0, result.output
    notes = json.loads(result.stdout)["notes"]
    assert any("metersPerUnit written as 0.01" in n for n in notes)  # the ICT files say no unit
    stage = Usd.Stage.Open(str(tmp_path / "out" / f"{seq.name}.usda"))
    assert validation_errors(stage) == []
    basis = read_basis(ict)
    assert list(UsdSkel.BindingAPI(stage.GetPrimAtPath("/Root/Face")).GetBlendShapesAttr().Get()) == list(basis.names)
    expect = expected_points(basis, ds, seq)
    for k in (0, 7, seq.n_frames - 1):
        np.testing.assert_allclose(skinned_points(stage, k), expect[k], atol=5e-5)  # cm-scale head: float32 sums of 53 shapes


def test_rig_stage_without_model_uses_the_recorded_basis_else_a_bound_placeholder(tmp_path):
    basis = toy_basis()
    write_npz_basis(tmp_path / "head", basis)
    basis = read_basis(tmp_path / "head")
    desc = rig_description(CHANNELS)
    desc.extra = {"basis": basis_reference(basis)}  # as retarget solve records it
    write_toy(tmp_path / "rig.zarr", "solved", desc, n=1)
    write_toy(tmp_path / "rig.zarr", "plain", rig_description(CHANNELS), n=1)
    store = open_store(tmp_path / "rig.zarr")
    solved = store["solved"]
    seq = solved.sequence(solved.sequences[0])
    report = export_dataset(solved, "usd", tmp_path / "solved")
    assert any(n.startswith("mesh: the basis the dataset was solved on") for n in report["notes"])
    stage = Usd.Stage.Open(str(tmp_path / "solved" / f"{seq.name}.usda"))
    assert validation_errors(stage) == []
    np.testing.assert_allclose(skinned_points(stage, 2), expected_points(basis, solved, seq)[2], atol=1e-5)

    plain = store["plain"]
    report = export_dataset(plain, "usd", tmp_path / "plain")
    assert any("placeholder" in n for n in report["notes"])
    stage = Usd.Stage.Open(str(tmp_path / "plain" / f"{seq.name}.usda"))
    assert validation_errors(stage) == []
    face = UsdSkel.BindingAPI(stage.GetPrimAtPath("/Root/Face"))
    assert list(face.GetBlendShapesAttr().Get()) == list(CHANNELS)  # the channels, by name, ready to rebind
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Root/Skeleton/Animation"))
    np.testing.assert_array_equal(np.array(anim.GetBlendShapeWeightsAttr().Get(4)), plain.sequence(seq.name).frames[4])


def test_vertex_stage_has_units_up_axis_and_a_time_sampled_extent(tmp_path):
    write_toy(tmp_path / "v.zarr", "mesh", vertex_description(n_vertices=12), n=1)  # units "mm"
    ds = open_store(tmp_path / "v.zarr")["mesh"]
    seq = ds.sequence(ds.sequences[0])
    export_dataset(ds, "usd", tmp_path / "out")
    stage = Usd.Stage.Open(str(tmp_path / "out" / f"{seq.name}.usdc"))
    assert validation_errors(stage) == []
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.001) and UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    extent = UsdGeom.Mesh(stage.GetPrimAtPath("/Root/Face")).GetExtentAttr()
    assert len(extent.GetTimeSamples()) == seq.n_frames
    for k in (0, seq.n_frames - 1):
        np.testing.assert_allclose(np.array(extent.Get(k)), [seq.vertices[k].min(0), seq.vertices[k].max(0)], atol=1e-6)


def test_validators_catch_what_the_old_stage_lacked():
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.Mesh.Define(stage, "/Face")
    errors = " ".join(validation_errors(stage))
    assert "metersPerUnit" in errors and "upAxis" in errors and "defaultPrim" in errors


def test_model_and_basis_misuse_are_one_line_errors(rig, tmp_path):
    folder, ds, _ = rig
    write_npz_basis(tmp_path / "head", toy_basis())
    with pytest.raises(ConfigError, match="give one"):
        export_dataset(ds, "usd", tmp_path / "x", options={"model": tmp_path / "head", "basis": tmp_path / "head"})
    write_toy(tmp_path / "v.zarr", "mesh", vertex_description(n_vertices=12), n=1)
    with pytest.raises(ConfigError, match="--model binds rig channels"):
        export_dataset(open_store(tmp_path / "v.zarr")["mesh"], "usd", tmp_path / "y", options={"model": tmp_path / "head"})
    result = CliRunner().invoke(app, ["export", str(folder / "rig.zarr"), "--format", "usd", "--model", str(tmp_path / "nothere.usda"),
                                      "--out", str(tmp_path / "z")])
    # an FdtoolsError is what `fdtools` prints as one "error: ..." line (no traceback)
    assert result.exit_code != 0 and isinstance(result.exception, FdtoolsError) and "nothere.usda" in str(result.exception)
    assert not (tmp_path / "z").exists()
