"""USD (usd-core): UsdSkel blend-shape weight animation for rig data, time-sampled points for meshes.

Rig data (``<seq>.usda``)::

    /Root                 SkelRoot
    /Root/Skeleton        Skeleton, skel:animationSource -> /Root/Skeleton/Animation
    /Root/Skeleton/Animation  SkelAnimation: blendShapes = channel names (token[]),
                              blendShapeWeights (float[]) time-sampled at time codes 0 .. T-1

With option ``basis`` (``--basis``), rig data also gets ``/Root/Face``: the basis's neutral mesh with
one ``BlendShape`` per shape, bound (``skel:blendShapes``, ``skel:skeleton``) to the animation, whose
``blendShapes`` are then the shape names, each weighted by the channel of its name.

Vertex data (``<seq>.usdc``, binary because of the size): ``/Root/Face`` is a Mesh with the faces and
``points`` time-sampled per frame. Both set ``timeCodesPerSecond`` and ``framesPerSecond`` to the
animation's fps, start/end time codes, and record store, dataset and sequence in the layer's
``customLayerData``. The audio is referenced from a ``UsdMedia.SpatialAudio`` prim (``/Root/Audio``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from fdtools.errors import MissingDependencyError
from fdtools.export.common import ExportInfo, atomic_file, file_stem, vertex_frames, write_audio_beside


def _pxr():
    try:
        from pxr import Sdf, Usd, UsdGeom, UsdMedia, UsdSkel, Vt
    except ImportError as err:
        raise MissingDependencyError("USD export needs usd-core (pip install 'fdtools[export]')") from err
    return Sdf, Usd, UsdGeom, UsdMedia, UsdSkel, Vt


def _define_basis_mesh(stage: Any, basis: Any, skeleton: Any) -> None:
    """/Root/Face: the basis's neutral mesh with one BlendShape per shape, bound to the skeleton's animation."""
    Sdf, Usd, UsdGeom, UsdMedia, UsdSkel, Vt = _pxr()
    mesh = UsdGeom.Mesh.Define(stage, "/Root/Face")
    faces = basis.faces if basis.faces is not None else np.zeros((0, 3), np.int64)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(basis.neutral, np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(faces.reshape(-1), np.int32)))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    targets, tokens = [], []
    for s, name in enumerate(basis.names):
        token = Sdf.Path.IsValidIdentifier(name) and name or f"shape_{s:03d}"
        shape = UsdSkel.BlendShape.Define(stage, f"/Root/Face/{token}")
        moved = np.nonzero(np.abs(basis.deltas[s]).max(axis=1) > 0)[0]
        shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(basis.deltas[s][moved], np.float32)))
        shape.CreatePointIndicesAttr(Vt.IntArray.FromNumpy(moved.astype(np.int32)))
        targets.append(shape.GetPath())
        tokens.append(name)
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateBlendShapesAttr(Vt.TokenArray(tokens))
    binding.CreateBlendShapeTargetsRel().SetTargets(targets)
    binding.CreateSkeletonRel().SetTargets([skeleton.GetPath()])


def write_usd(seq: Any, info: ExportInfo, path: Path, audio_name: str | None, basis: Any = None) -> None:
    Sdf, Usd, UsdGeom, UsdMedia, UsdSkel, Vt = _pxr()
    stage = Usd.Stage.CreateNew(str(path))
    if stage is None:
        raise OSError(f"{path}: USD could not create the stage")
    fps = float(seq.fps)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(max(0, seq.n_frames - 1))
    stage.GetRootLayer().customLayerData = {"fdtools": {"store": info.store, "dataset": info.dataset, "sequence": seq.name,
                                                        "fps": fps, "frames": int(seq.n_frames), "kind": info.kind}}
    root = UsdSkel.Root.Define(stage, "/Root")
    stage.SetDefaultPrim(root.GetPrim())
    if info.kind == "rig":
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
        skeleton = UsdSkel.Skeleton.Define(stage, "/Root/Skeleton")
        anim = UsdSkel.Animation.Define(stage, "/Root/Skeleton/Animation")
        names, frames = list(info.channel_names or []), seq.frames
        if basis is not None:  # weights per shape, from the channel bound to it by name
            from fdtools.retarget.matching import columns_by_name

            columns = columns_by_name(names, list(basis.names))
            names = list(basis.names)
            frames = np.where(columns[None, :] >= 0, frames[:, np.maximum(columns, 0)], 0.0).astype(np.float32)
            _define_basis_mesh(stage, basis, skeleton)
        anim.CreateBlendShapesAttr(Vt.TokenArray(names))
        weights = anim.CreateBlendShapeWeightsAttr()
        for k in range(seq.n_frames):
            weights.Set(Vt.FloatArray.FromNumpy(np.ascontiguousarray(frames[k], np.float32)), float(k))
        binding = UsdSkel.BindingAPI.Apply(skeleton.GetPrim())
        binding.CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    else:
        mesh = UsdGeom.Mesh.Define(stage, "/Root/Face")
        faces = info.faces if info.faces is not None else np.zeros((0, 3), np.int64)
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, np.int32)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(faces.reshape(-1), np.int32)))
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        points = mesh.CreatePointsAttr()
        frames = vertex_frames(seq)
        for k in range(seq.n_frames):
            points.Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(frames[k], np.float32)), float(k))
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
