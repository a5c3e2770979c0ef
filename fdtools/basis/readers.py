"""Read a blendshape basis from the files rigs come as; :func:`read_basis` picks the reader.

* **npz of sparse deltas** (``expression_deltas.npz`` of the ICT Face Model): ``names`` (shape order)
  and per shape ``<name>/index`` (int vertex ids) and ``<name>/delta`` ((n, 3), shape minus neutral).
  The neutral is an OBJ/PLY beside it (the one mesh whose name contains ``neutral``, or the only mesh),
  or arrays ``neutral`` (V, 3) and ``faces`` (F, 3) in the npz itself. Read with ``allow_pickle=False``.
  A folder holding one such npz is read the same way (``--basis ictface/``).
* **a folder of OBJ/PLY shapes** beside a neutral: the neutral is the mesh whose name contains
  ``neutral``; every other mesh is a shape named by its file stem.
* **glTF/GLB**: the first mesh with morph targets; its primitives' POSITIONs are the neutral, each
  target's POSITION the delta; names from ``mesh.extras.targetNames``.
* **USD**: the first Mesh with ``UsdSkel`` BlendShape children: points, faces, and each BlendShape's
  ``offsets`` (at ``pointIndices`` when authored).
* **a store dataset** written by ``fdtools basis`` helpers (:mod:`.storage`): ``STORE`` (its one basis
  dataset) or ``STORE/DATASET``.

Every reader raises :class:`fdtools.errors.FormatError` naming the file for bad input (shapes of
another vertex count, missing names, non-finite values).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from fdtools.basis.model import BlendshapeBasis
from fdtools.errors import FormatError, MissingDependencyError, SourceNotFoundError
from fdtools.untrusted.documents import parse_json
from fdtools.formats.meshes import MESH_SUFFIXES, read_mesh
from fdtools.retarget.rigfiles import GLTF_SUFFIXES, USD_SUFFIXES

BASIS_ENV = "FDTOOLS_BASIS"
ICT_REGION_KEYS = {"idx_to_fitting_verts": "fitting", "idx_to_rigid_verts": "rigid", "idx_to_landmark_verts": "landmarks"}


def read_basis(path: str | Path) -> BlendshapeBasis:
    """The blendshape basis at ``path`` (see the module docstring for the layouts)."""
    path = Path(path)
    from fdtools.basis.storage import basis_in_store, is_store_path

    if is_store_path(path):
        return basis_in_store(path)
    if not path.exists():
        raise SourceNotFoundError(f"{path}: basis not found (a folder, .npz, .gltf/.glb, .usd or store)")
    suffix = path.suffix.lower()
    if path.is_dir():
        npz = sorted(path.glob("*.npz"))
        if len(npz) > 1:
            raise FormatError(path, f"{len(npz)} .npz files; name one of them as the basis")
        return read_npz_basis(npz[0]) if npz else read_mesh_folder_basis(path)
    if suffix == ".npz":
        return read_npz_basis(path)
    if suffix in GLTF_SUFFIXES:
        return read_gltf_basis(path)
    if suffix in USD_SUFFIXES:
        return read_usd_basis(path)
    raise FormatError(path, f"unsupported basis file type {suffix!r} (a folder, .npz, .gltf/.glb, .usd*, or a store)")


def default_basis_path() -> Path | None:
    """The head ARKit-named rig data is shown on when no ``--basis`` is given: ``$FDTOOLS_BASIS``, else the
    ICT Face Model in the shared data folder (``ictface/``), else None (the schematic face). The ICT head
    is not package data: its 7 MB would triple the wheel."""
    import os

    from fdtools.synth.face_model import shared_data_dir

    env = os.environ.get(BASIS_ENV)
    if env:
        return Path(env)
    shared = shared_data_dir()
    candidate = shared / "ictface" if shared is not None else None
    return candidate if candidate is not None and (candidate / "expression_deltas.npz").is_file() else None


def _meshes(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in MESH_SUFFIXES)


def _neutral_file(folder: Path, meshes: list[Path]) -> Path:
    named = [p for p in meshes if "neutral" in p.stem.lower()]
    if len(named) == 1:
        return named[0]
    if len(named) > 1:
        raise FormatError(folder, f"{len(named)} meshes named 'neutral' ({', '.join(p.name for p in named)}); keep one")
    raise FormatError(folder, "no neutral mesh (an .obj/.ply whose name contains 'neutral')")


def _ict_regions(folder: Path, n_vertices: int) -> dict[str, np.ndarray]:
    """Vertex index lists of an ICT-FaceKit ``vertex_indices.json`` beside the basis, if any."""
    path = folder / "vertex_indices.json"
    if not path.is_file():
        return {}
    try:
        doc = parse_json(path.read_text(), path)
    except (OSError, UnicodeDecodeError) as err:
        raise FormatError(path, f"unreadable JSON ({err})") from err
    regions = {}
    for key, name in ICT_REGION_KEYS.items():
        values = doc.get(key) if isinstance(doc, dict) else None
        if isinstance(values, list) and values and all(isinstance(v, int) and 0 <= v < n_vertices for v in values):
            regions[name] = np.unique(np.asarray(values, np.int64))
    return regions


def read_npz_basis(path: str | Path) -> BlendshapeBasis:
    """An npz of sparse deltas (``names``, ``<name>/index``, ``<name>/delta``) and its neutral."""
    path = Path(path)
    try:
        archive = np.load(path, allow_pickle=False)
        arrays = {k: archive[k] for k in archive.files}
    except Exception as err:  # zipfile/numpy raise several types for a damaged file
        raise FormatError(path, f"not a readable .npz ({type(err).__name__}: {err})") from err
    if "names" not in arrays:
        raise FormatError(path, "no 'names' array (the shape order)")
    names = [str(n) for n in arrays["names"].reshape(-1)]
    if "neutral" in arrays:
        neutral, faces, neutral_source = arrays["neutral"], arrays.get("faces"), f"{path}:neutral"
    else:
        neutral_path = _neutral_file(path.parent, _meshes(path.parent))
        neutral, faces = read_mesh(neutral_path)
        neutral_source = str(neutral_path)
    neutral = np.asarray(neutral, np.float32)
    if neutral.ndim != 2 or neutral.shape[1] != 3:
        raise FormatError(neutral_source, f"neutral must be (V, 3), got {neutral.shape}")
    n_vertices = len(neutral)
    deltas = np.zeros((len(names), n_vertices, 3), np.float32)
    for s, name in enumerate(names):
        if f"{name}/index" not in arrays or f"{name}/delta" not in arrays:
            raise FormatError(path, f"shape {name!r}: no '{name}/index' and '{name}/delta' arrays")
        index, delta = arrays[f"{name}/index"], arrays[f"{name}/delta"]
        if not np.issubdtype(index.dtype, np.integer) or index.ndim != 1 or delta.shape != (len(index), 3):
            raise FormatError(path, f"shape {name!r}: index {index.shape} and delta {delta.shape} do not pair up as (n,) and (n, 3)")
        if len(index) and (index.min() < 0 or index.max() >= n_vertices):
            raise FormatError(path, f"shape {name!r}: vertex index {int(index.max())} outside the {n_vertices}-vertex neutral {neutral_source}")
        deltas[s, index] = delta
    regions = _ict_regions(path.parent, n_vertices)
    units = str(arrays["units"]) if "units" in arrays else "unknown"
    return BlendshapeBasis(neutral, tuple(names), deltas, faces, units, regions, str(path))


def read_mesh_folder_basis(folder: str | Path) -> BlendshapeBasis:
    """A folder of OBJ/PLY shapes beside a neutral mesh; every shape must have the neutral's vertex count."""
    folder = Path(folder)
    meshes = _meshes(folder)
    neutral_path = _neutral_file(folder, meshes)
    neutral, faces = read_mesh(neutral_path)
    shapes = [p for p in meshes if p != neutral_path]
    if not shapes:
        raise FormatError(folder, "no shape meshes beside the neutral")
    names = [p.stem for p in shapes]
    if len(set(names)) != len(names):
        raise FormatError(folder, "two shape files share a name (e.g. an .obj and a .ply of one shape)")
    deltas = np.zeros((len(shapes), len(neutral), 3), np.float32)
    for s, shape_path in enumerate(shapes):
        vertices, _ = read_mesh(shape_path)
        if len(vertices) != len(neutral):
            raise FormatError(shape_path, f"{len(vertices)} vertices, but the neutral {neutral_path.name} has {len(neutral)}")
        deltas[s] = vertices - neutral
    return BlendshapeBasis(neutral, tuple(names), deltas, faces, "unknown", _ict_regions(folder, len(neutral)), str(folder))


# -- glTF ----------------------------------------------------------------------------------------

_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def _accessor(path: Path, doc: Any, blob: bytes, index: int) -> np.ndarray:
    """An accessor's data as (count, width) (byte stride and sparse substitution honoured)."""
    acc = doc.accessors[index]
    dtype = np.dtype(_COMPONENTS.get(acc.componentType, np.float32))
    if acc.componentType not in _COMPONENTS or acc.type not in _WIDTH:
        raise FormatError(path, f"accessor {index}: unsupported component type {acc.componentType} / {acc.type}")
    width = _WIDTH[acc.type]
    out = np.zeros((acc.count, width), dtype)
    if acc.bufferView is not None:
        view = doc.bufferViews[acc.bufferView]
        start = (view.byteOffset or 0) + (acc.byteOffset or 0)
        stride = view.byteStride or dtype.itemsize * width
        end = start + stride * (acc.count - 1) + dtype.itemsize * width
        if acc.count and end > len(blob):
            raise FormatError(path, f"accessor {index}: reads past the end of the buffer")
        raw = np.frombuffer(blob, np.uint8, count=max(0, end - start), offset=start) if acc.count else np.zeros(0, np.uint8)
        rows = np.lib.stride_tricks.as_strided(raw, shape=(acc.count, dtype.itemsize * width), strides=(stride, 1)) if acc.count else raw.reshape(0, dtype.itemsize * width)
        out = np.ascontiguousarray(rows).view(dtype).reshape(acc.count, width).copy()
    if acc.sparse is not None and acc.sparse.count:
        sp = acc.sparse
        idx_dtype = np.dtype(_COMPONENTS[sp.indices.componentType])
        iv, vv = doc.bufferViews[sp.indices.bufferView], doc.bufferViews[sp.values.bufferView]
        ids = np.frombuffer(blob, idx_dtype, sp.count, (iv.byteOffset or 0) + (sp.indices.byteOffset or 0)).astype(np.int64)
        vals = np.frombuffer(blob, dtype, sp.count * width, (vv.byteOffset or 0) + (sp.values.byteOffset or 0)).reshape(sp.count, width)
        if ids.size and (ids.min() < 0 or ids.max() >= acc.count):
            raise FormatError(path, f"accessor {index}: sparse index outside its {acc.count} elements")
        out[ids] = vals
    return out


def read_gltf_basis(path: str | Path) -> BlendshapeBasis:
    """The first glTF/GLB mesh with named morph targets as a basis (all its triangle primitives joined)."""
    from fdtools.formats.gltf_file import read_gltf

    path = Path(path)
    doc = read_gltf(path, buffers=True)
    blob = bytes(doc.binary_blob() or b"")
    for mesh in doc.meshes:
        prims = [p for p in mesh.primitives if p.targets]
        if not prims:
            continue
        extras = mesh.extras if isinstance(mesh.extras, dict) else {}
        names = extras.get("targetNames") or next((p.extras["targetNames"] for p in prims if isinstance(p.extras, dict) and p.extras.get("targetNames")), None)
        n_targets = len(prims[0].targets)
        if not names or len(names) != n_targets or any(len(p.targets) != n_targets for p in prims):
            raise FormatError(path, f"mesh {mesh.name!r}: {n_targets} morph targets need as many names in mesh.extras.targetNames")
        neutral_parts, delta_parts, face_parts, offset = [], [], [], 0
        for prim in prims:
            if prim.mode not in (None, 4):
                raise FormatError(path, f"mesh {mesh.name!r}: primitive mode {prim.mode} (only triangles)")
            position = _accessor(path, doc, blob, prim.attributes.POSITION).astype(np.float32)
            neutral_parts.append(position)
            deltas = []
            for t, target in enumerate(prim.targets):
                target_position = target.get("POSITION") if isinstance(target, dict) else target.POSITION  # parsed files give dicts
                if target_position is None:
                    deltas.append(np.zeros_like(position))
                    continue
                delta = _accessor(path, doc, blob, target_position).astype(np.float32)
                if delta.shape != position.shape:
                    raise FormatError(path, f"morph target {names[t]!r}: {len(delta)} vertices, but the mesh has {len(position)}")
                deltas.append(delta)
            delta_parts.append(np.stack(deltas))
            if prim.indices is not None:
                face_parts.append(_accessor(path, doc, blob, prim.indices).reshape(-1, 3).astype(np.int64) + offset)
            else:
                face_parts.append(np.arange(len(position), dtype=np.int64).reshape(-1, 3) + offset)
            offset += len(position)
        return BlendshapeBasis(np.concatenate(neutral_parts), tuple(str(n) for n in names), np.concatenate(delta_parts, axis=1),
                               np.concatenate(face_parts) if face_parts else None, "m", {}, str(path))
    raise FormatError(path, "no mesh with morph targets")


# -- USD -----------------------------------------------------------------------------------------

def read_usd_basis(path: str | Path) -> BlendshapeBasis:
    """The first USD Mesh with BlendShape children (UsdSkel) as a basis."""
    from fdtools.retarget.rigfiles import open_usd_stage

    path = Path(path)
    stage = open_usd_stage(path)
    from pxr import UsdGeom, UsdSkel
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        shapes = [c for c in prim.GetChildren() if c.IsA(UsdSkel.BlendShape)]
        targets = UsdSkel.BindingAPI(prim).GetBlendShapeTargetsRel().GetTargets() if prim.HasAPI(UsdSkel.BindingAPI) else []
        if targets:
            shapes = [stage.GetPrimAtPath(t) for t in targets if stage.GetPrimAtPath(t).IsA(UsdSkel.BlendShape)] or shapes
        if not shapes:
            continue
        mesh = UsdGeom.Mesh(prim)
        neutral = np.asarray(mesh.GetPointsAttr().Get() or [], np.float32).reshape(-1, 3)
        counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get() or [], np.int64)
        indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get() or [], np.int64)
        faces = _fan_triangles(path, counts, indices)
        tokens = UsdSkel.BindingAPI(prim).GetBlendShapesAttr().Get() if prim.HasAPI(UsdSkel.BindingAPI) else None
        names = [str(t) for t in tokens] if tokens and len(tokens) == len(shapes) else [s.GetName() for s in shapes]
        deltas = np.zeros((len(shapes), len(neutral), 3), np.float32)
        for s, shape_prim in enumerate(shapes):
            shape = UsdSkel.BlendShape(shape_prim)
            offsets = np.asarray(shape.GetOffsetsAttr().Get() or [], np.float32).reshape(-1, 3)
            point_indices = shape.GetPointIndicesAttr().Get()
            index = np.asarray(point_indices, np.int64) if point_indices else np.arange(len(offsets))
            if len(index) != len(offsets) or (len(index) and (index.min() < 0 or index.max() >= len(neutral))):
                raise FormatError(path, f"blend shape {names[s]!r}: {len(offsets)} offsets do not fit the {len(neutral)}-point mesh {prim.GetPath()}")
            deltas[s, index] = offsets
        return BlendshapeBasis(neutral, tuple(names), deltas, faces, "unknown", {}, str(path))
    raise FormatError(path, "no Mesh with UsdSkel BlendShape children")


def _fan_triangles(path: Path, counts: np.ndarray, indices: np.ndarray) -> np.ndarray | None:
    if not len(counts):
        return None
    if counts.sum() != len(indices) or counts.min() < 3:
        raise FormatError(path, "faceVertexCounts and faceVertexIndices disagree")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    tris = [np.stack([indices[s] * np.ones(c - 2, np.int64), indices[s + 1:s + c - 1], indices[s + 2:s + c]], axis=1)
            for s, c in zip(starts, counts)]
    return np.concatenate(tris)
