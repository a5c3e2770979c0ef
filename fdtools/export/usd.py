"""USD (usd-core): UsdSkel blend-shape weight animation for rig data, time-sampled points for meshes.

Rig data (``<seq>.usda``)::

    /Root                 SkelRoot
    /Root/Skeleton        Skeleton, skel:animationSource -> /Root/Skeleton/Animation
    /Root/Skeleton/Animation  SkelAnimation: blendShapes = channel names (token[]),
                              blendShapeWeights (float[]) time-sampled at time codes 0 .. T-1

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


def write_usd(seq: Any, info: ExportInfo, path: Path, audio_name: str | None) -> None:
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
        anim.CreateBlendShapesAttr(Vt.TokenArray(list(info.channel_names or [])))
        weights = anim.CreateBlendShapeWeightsAttr()
        frames = seq.frames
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
        write_usd(seq, info, tmp, audio.name if audio else None)
    return [path] + ([audio] if audio else [])
