"""USD (usd-core): complete, playable stages: a bound blend-shape mesh for rig data, time-sampled points for meshes.

Rig data (``<seq>.usda``)::

    /Root                       SkelRoot (default prim)
    /Root/Skeleton              Skeleton with one identity joint, ``root``; skel:animationSource -> Animation
    /Root/Skeleton/Animation    SkelAnimation: blendShapes (token[]) and blendShapeWeights (float[])
                                time-sampled at time codes 0 .. T-1; the root joint's rest transform
    /Root/Face                  Mesh, SkelBindingAPI: skel:skeleton, skel:blendShapes,
                                skel:blendShapeTargets, rigidly bound to ``root``
    /Root/Face/<shape>          BlendShape: offsets at pointIndices (the vertices the shape moves)

The mesh and its shapes come from the rig: option ``basis`` (``--model`` or ``--basis``: a USD, glTF
or OBJ/PLY-folder rig, or an npz basis, read by :func:`fdtools.basis.read_basis`), else the basis the
dataset was solved on (``retarget solve`` records it) when it can still be read and is unchanged,
else a one-triangle placeholder whose zero-offset shapes, one per channel, carry the names and the
binding (the report says so). Each shape is weighted by the channel of its name (exact, else the
same ARKit spelling: ``browInnerUp`` drives ``browInnerUp_L`` and ``_R``). UsdSkel evaluates the
mesh at time t as ``points + sum_s weight_s(t) * offsets_s``, exactly
:meth:`fdtools.basis.BlendshapeBasis.evaluate`.

Vertex data (``<seq>.usdc``, binary because of the size): ``/Root/Face`` is a Mesh with the faces and
``points`` and ``extent`` time-sampled per frame.

Both set ``upAxis`` Y (VOCASET's FLAME frame and the ICT head are Y-up; coordinates are written as
stored, so a head in another frame, BIWI's scanner or Multiface's capture frame, keeps its own
orientation), ``metersPerUnit`` from the units of the
geometry (``m``, ``cm``, ``mm``; any other units - normalised or unknown - get 0.01, USD's own
default, and a note), ``timeCodesPerSecond`` and ``framesPerSecond`` to the animation's fps, start
and end time codes, and record store, dataset and sequence in the layer's ``customLayerData``. The
audio is referenced from a ``UsdMedia.SpatialAudio`` prim (``/Root/Audio``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from fdtools.errors import MissingDependencyError
from fdtools.export.common import ExportInfo, atomic_file, file_stem, vertex_frames, write_audio_beside

METERS_PER_UNIT = {"m": 1.0, "cm": 0.01, "mm": 0.001}
UNKNOWN_METERS_PER_UNIT = 0.01  # what a consumer assumes of a stage that says nothing
ROOT_JOINT = "root"
PLACEHOLDER_SOURCE = "placeholder"


def _pxr():
    try:
        from pxr import Gf, Sdf, Usd, UsdGeom, UsdMedia, UsdSkel, Vt
    except ImportError as err:
        raise MissingDependencyError("USD export needs usd-core (pip install 'fdtools[export]')") from err
    return Gf, Sdf, Usd, UsdGeom, UsdMedia, UsdSkel, Vt


def meters_per_unit(units: str) -> float | None:
    """metersPerUnit for a length unit; None for units that are not one (normalised, unknown)."""
    return METERS_PER_UNIT.get(str(units).strip().lower())


def placeholder_basis(channels: list[str]) -> Any:
    """One triangle with a zero-offset shape per channel: a valid binding target for a rig of those names."""
    from fdtools.basis import BlendshapeBasis

    triangle = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    return BlendshapeBasis(triangle, tuple(channels), np.zeros((len(channels), 3, 3), np.float32), np.array([[0, 1, 2]]),
                           "unknown", {}, PLACEHOLDER_SOURCE)


def recorded_basis(info: ExportInfo) -> Any:
    """The basis a rig dataset names (``extra.basis``, written by ``retarget solve``) when it still reads
    and its digest matches; else None."""
    from fdtools.basis import read_basis
    from fdtools.basis.storage import basis_digest

    reference = info.extra.get("basis")
    if not isinstance(reference, dict) or not isinstance(reference.get("source"), str):
        return None
    try:
        basis = read_basis(reference["source"])
    except Exception:  # moved, deleted or unreadable since the solve: fall back to the placeholder
        return None
    return basis if basis_digest(basis) == reference.get("sha256") else None


def _stage_metadata(stage: Any, seq: Any, info: ExportInfo, units: str) -> None:
    _, _, _, UsdGeom, _, _, _ = _pxr()
    fps = float(seq.fps)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(max(0, seq.n_frames - 1))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit(units) or UNKNOWN_METERS_PER_UNIT)
    stage.GetRootLayer().customLayerData = {"fdtools": {"store": info.store, "dataset": info.dataset, "sequence": seq.name,
                                                        "fps": fps, "frames": int(seq.n_frames), "kind": info.kind, "units": units}}


def _mesh(stage: Any, path: str, faces: np.ndarray | None, points: np.ndarray | None) -> Any:
    _, _, _, UsdGeom, _, _, Vt = _pxr()
    mesh = UsdGeom.Mesh.Define(stage, path)
    faces = faces if faces is not None else np.zeros((0, 3), np.int64)
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(faces.reshape(-1), np.int32)))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    if points is not None:
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(points, np.float32)))
        mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(_extent(points)))
    return mesh


def _extent(points: np.ndarray) -> np.ndarray:
    return np.stack([points.min(axis=0), points.max(axis=0)]).astype(np.float32)


def _prim_names(names: tuple[str, ...]) -> list[str]:
    """A valid, unique prim name per shape (the shape name where it is an identifier)."""
    _, Sdf, _, _, _, _, _ = _pxr()
    used: set[str] = set()
    out = []
    for s, name in enumerate(names):
        token = name if Sdf.Path.IsValidIdentifier(name) else f"shape_{s:03d}"
        while token in used:
            token = f"{token}_{s}"
        used.add(token)
        out.append(token)
    return out


def _write_rig(stage: Any, seq: Any, info: ExportInfo, basis: Any) -> None:
    Gf, _, _, _, _, UsdSkel, Vt = _pxr()
    from fdtools.basis import ChannelBinding
    from fdtools.retarget.matching import columns_by_name

    channels = list(info.channel_names or [])
    binding = ChannelBinding(tuple(channels), basis.names, columns_by_name(channels, list(basis.names)))
    identity = Gf.Matrix4d(1.0)

    skeleton = UsdSkel.Skeleton.Define(stage, "/Root/Skeleton")
    skeleton.CreateJointsAttr(Vt.TokenArray([ROOT_JOINT]))
    skeleton.CreateBindTransformsAttr(Vt.Matrix4dArray([identity]))
    skeleton.CreateRestTransformsAttr(Vt.Matrix4dArray([identity]))

    anim = UsdSkel.Animation.Define(stage, "/Root/Skeleton/Animation")
    anim.CreateJointsAttr(Vt.TokenArray([ROOT_JOINT]))
    anim.CreateTranslationsAttr(Vt.Vec3fArray([Gf.Vec3f(0, 0, 0)]))
    anim.CreateRotationsAttr(Vt.QuatfArray([Gf.Quatf(1, 0, 0, 0)]))
    anim.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)]))
    anim.CreateBlendShapesAttr(Vt.TokenArray(list(basis.names)))
    weights = anim.CreateBlendShapeWeightsAttr()
    for k, frame in enumerate(binding.shape_weights(seq.frames)):
        weights.Set(Vt.FloatArray.FromNumpy(np.ascontiguousarray(frame, np.float32)), float(k))
    UsdSkel.BindingAPI.Apply(skeleton.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])

    mesh = _mesh(stage, "/Root/Face", basis.faces, basis.neutral)
    targets = []
    for s, token in enumerate(_prim_names(basis.names)):
        shape = UsdSkel.BlendShape.Define(stage, f"/Root/Face/{token}")
        moved = np.nonzero(np.abs(basis.deltas[s]).max(axis=1) > 0)[0]
        if not len(moved):  # a shape that moves nothing still needs one offset to be a valid target
            moved = np.zeros(1, np.int64)
        shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(basis.deltas[s][moved], np.float32)))
        shape.CreatePointIndicesAttr(Vt.IntArray.FromNumpy(moved.astype(np.int32)))
        targets.append(shape.GetPath())
    bind = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    bind.CreateSkeletonRel().SetTargets([skeleton.GetPath()])
    bind.CreateBlendShapesAttr(Vt.TokenArray(list(basis.names)))
    bind.CreateBlendShapeTargetsRel().SetTargets(targets)
    bind.SetRigidJointInfluence(0, 1.0)  # every point follows the (static) root joint: blend shapes do the motion
    bind.CreateGeomBindTransformAttr(identity)


def _write_vertices(stage: Any, seq: Any, info: ExportInfo) -> None:
    _, _, _, _, _, _, Vt = _pxr()
    mesh = _mesh(stage, "/Root/Face", info.faces, None)
    points, extent = mesh.CreatePointsAttr(), mesh.CreateExtentAttr()
    for k, frame in enumerate(vertex_frames(seq)):
        points.Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(frame, np.float32)), float(k))
        extent.Set(Vt.Vec3fArray.FromNumpy(_extent(frame)), float(k))


def write_usd(seq: Any, info: ExportInfo, path: Path, audio_name: str | None, basis: Any = None) -> None:
    """Write the stage of one sequence at ``path``; rig data is bound to ``basis`` (default: a placeholder)."""
    _, Sdf, Usd, _, UsdMedia, UsdSkel, _ = _pxr()
    stage = Usd.Stage.CreateNew(str(path))
    if stage is None:
        raise OSError(f"{path}: USD could not create the stage")
    root = UsdSkel.Root.Define(stage, "/Root")
    stage.SetDefaultPrim(root.GetPrim())
    if info.kind == "rig":
        basis = basis if basis is not None else placeholder_basis(list(info.channel_names or []))
        _stage_metadata(stage, seq, info, basis.units)
        _write_rig(stage, seq, info, basis)
    else:
        _stage_metadata(stage, seq, info, info.units)
        _write_vertices(stage, seq, info)
    if audio_name:
        audio = UsdMedia.SpatialAudio.Define(stage, "/Root/Audio")
        audio.CreateFilePathAttr(Sdf.AssetPath(f"./{audio_name}"))
        audio.CreateAuralModeAttr(UsdMedia.Tokens.nonSpatial)
    stage.GetRootLayer().Save()


def export_usd(seq: Any, info: ExportInfo, out_dir: Path, options: dict[str, Any]) -> list[Path]:
    stem = file_stem(seq.name)
    path = out_dir / f"{stem}.{'usda' if info.kind == 'rig' else 'usdc'}"
    audio = write_audio_beside(seq, out_dir / f"{stem}.wav")
    with atomic_file(path) as tmp:
        write_usd(seq, info, tmp, audio.name if audio else None, basis=options.get("basis"))
    return [path] + ([audio] if audio else [])
