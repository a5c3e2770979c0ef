"""Small mesh I/O helpers shared by the vertex-format readers and the synthetic writers.

* OBJ is parsed here directly (``v`` and ``f`` lines only): dataset OBJs carry ``vt``/``vn`` groups
  and texture references, and general loaders may split or reorder vertices to match UVs, which
  would break the per-index correspondence every dataset relies on. Vertex order is kept exactly.
* PLY goes through trimesh's PLY parser (``process=False`` semantics: nothing merged or reordered).

All readers return ``(vertices (V, 3) float32, faces (F, 3) int64 0-based or None)`` and raise
:class:`fdtools.errors.FormatError` naming the file for malformed input.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from fdtools.errors import FormatError, SourceNotFoundError

MESH_SUFFIXES = (".obj", ".ply")


def read_mesh(path: str | Path, *, need_faces: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
    """Read an OBJ or PLY mesh, keeping the file's vertex order.

    Args:
        path: ``.obj`` or ``.ply`` file.
        need_faces: raise when the file has no faces.

    Returns:
        ``(vertices, faces)``: (V, 3) float32 and (F, 3) int64 (``None`` when the file has no faces).
    """
    path = Path(path)
    if not path.is_file():
        raise SourceNotFoundError(f"{path}: mesh file not found")
    suffix = path.suffix.lower()
    if suffix == ".obj":
        vertices, faces = read_obj(path)
    elif suffix == ".ply":
        vertices, faces = read_ply(path)
    else:
        raise FormatError(path, f"unsupported mesh type {suffix!r} (expected .obj or .ply)")
    if need_faces and faces is None:
        raise FormatError(path, "mesh has no faces")
    return vertices, faces


def read_obj(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """Parse the ``v`` and ``f`` lines of a Wavefront OBJ (1-based, optional ``a/b/c`` groups).

    Polygons with more than three corners are fan-triangulated; negative (relative) indices are
    resolved. Vertex colours after x y z are ignored.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as err:
        raise FormatError(path, f"unreadable OBJ ({err})") from err
    fast = _read_obj_fast(text)
    if fast is not None:
        vertices, faces = fast
        _check_faces(path, faces, len(vertices))
        return vertices, faces
    vertex_rows: list[list[str]] = []
    face_rows: list[list[int]] = []
    for line_no, line in enumerate(text.splitlines(), start=1):
        if line.startswith("v "):
            tokens = line.split()
            if len(tokens) < 4:
                raise FormatError(path, f"line {line_no}: vertex line needs 3 coordinates")
            vertex_rows.append(tokens[1:4])
        elif line.startswith("f "):
            corners = []
            for token in line.split()[1:]:
                head = token.split("/", 1)[0]
                try:
                    index = int(head)
                except ValueError:
                    raise FormatError(path, f"line {line_no}: bad face index {token!r}") from None
                # OBJ indices are 1-based; negative ones count back from the last vertex so far.
                corners.append(index - 1 if index > 0 else len(vertex_rows) + index)
            if len(corners) < 3:
                raise FormatError(path, f"line {line_no}: face needs at least 3 corners")
            for k in range(1, len(corners) - 1):
                face_rows.append([corners[0], corners[k], corners[k + 1]])
    if not vertex_rows:
        raise FormatError(path, "OBJ has no vertex ('v') lines")
    try:
        vertices = np.asarray(vertex_rows, dtype=np.float64).astype(np.float32)
    except ValueError as err:
        raise FormatError(path, f"non-numeric vertex coordinate ({err})") from err
    faces = np.asarray(face_rows, dtype=np.int64).reshape(-1, 3) if face_rows else None
    _check_faces(path, faces, len(vertices))
    return vertices, faces


_SLASH_GROUPS = re.compile(r"/[^\s]*")


def _read_obj_fast(text: str) -> tuple[np.ndarray, np.ndarray | None] | None:
    """Vectorised parse of the common case (x y z vertices, positive-index triangles); None otherwise.

    Real templates have ~10^5 lines, which the line-by-line parser below reads in ~0.5 s; this path
    takes a few tens of ms. Anything unusual (colours, polygons, negative indices) falls back.
    """
    lines = text.splitlines()
    v_lines = [line[2:] for line in lines if line.startswith("v ")]
    f_lines = [line[2:] for line in lines if line.startswith("f ")]
    if not v_lines:
        return None
    v_tokens = " ".join(v_lines).split()
    if len(v_tokens) != 3 * len(v_lines):
        return None
    try:
        vertices = np.array(v_tokens, dtype=np.float64).reshape(-1, 3).astype(np.float32)
    except ValueError:
        return None
    if not f_lines:
        return vertices, None
    f_tokens = _SLASH_GROUPS.sub("", " ".join(f_lines)).split()
    if len(f_tokens) != 3 * len(f_lines):
        return None
    try:
        faces = np.array(f_tokens, dtype=np.int64).reshape(-1, 3)
    except ValueError:
        return None
    if (faces <= 0).any():
        return None
    return vertices, faces - 1


def read_ply(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """Parse an ASCII or binary PLY with trimesh's parser (no merging, no reordering)."""
    from trimesh.exchange.ply import load_ply

    path = Path(path)
    _check_ply_counts(path)
    try:
        with open(path, "rb") as fh:
            loaded = load_ply(fh, prefer_color="vertex")
    except Exception as err:  # trimesh raises ValueError/KeyError/struct.error on broken files
        raise FormatError(path, f"unreadable PLY ({type(err).__name__}: {err})") from err
    vertices = np.asarray(loaded.get("vertices", np.zeros((0, 3))), dtype=np.float32)
    if vertices.ndim != 2 or vertices.shape[0] == 0 or vertices.shape[1] != 3:
        raise FormatError(path, "PLY has no x, y, z vertices")
    faces = loaded.get("faces")
    faces = None if faces is None or len(faces) == 0 else np.asarray(faces, dtype=np.int64)
    if faces is not None and (faces.ndim != 2 or faces.shape[1] != 3):
        raise FormatError(path, "PLY faces are not triangles")
    _check_faces(path, faces, len(vertices))
    return vertices, faces


PLY_HEADER_LIMIT = 1 << 16


def _check_ply_counts(path: Path) -> None:
    """Refuse a PLY whose header declares more elements than its bytes can hold (before parsing it)."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            head = fh.read(PLY_HEADER_LIMIT)
    except OSError as err:
        raise FormatError(path, f"unreadable PLY ({err})") from err
    if size == 0:
        raise FormatError(path, "empty file (0 bytes)")
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        raise FormatError(path, "not a PLY file (no 'ply' magic or no end_header in the first 64 KiB)")
    body = size - end
    for line in head[:end].decode("ascii", errors="replace").splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0] == "element":
            try:
                count = int(parts[2])
            except ValueError:
                raise FormatError(path, f"header: element count {parts[2]!r} is not an integer") from None
            if count < 0 or count > body:  # every element takes at least one byte (ASCII or binary)
                raise FormatError(path, f"header declares {count} {parts[1]} elements but the file body has only {body} bytes")


def _check_faces(path: Path, faces: np.ndarray | None, n_vertices: int) -> None:
    if faces is not None and len(faces) and (faces.min() < 0 or faces.max() >= n_vertices):
        raise FormatError(path, f"face index out of range 0..{n_vertices - 1} (found {int(faces.min())}..{int(faces.max())})")


def write_obj(path: str | Path, vertices: np.ndarray, faces: np.ndarray | None = None, *, comment: str | None = None) -> None:
    """Write ``v`` lines (and 1-based ``f`` lines when ``faces`` is given) as a text OBJ."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    with open(path, "w", encoding="ascii", newline="\n") as fh:
        if comment:
            fh.write(f"# {comment}\n")
        np.savetxt(fh, vertices, fmt="v %.9g %.9g %.9g")
        if faces is not None:
            np.savetxt(fh, np.asarray(faces, dtype=np.int64).reshape(-1, 3) + 1, fmt="f %d %d %d")


def write_ply(path: str | Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Write a binary little-endian PLY laid out like the dataset topology files.

    Header ``format binary_little_endian 1.0``, ``property float x/y/z`` and
    ``property list uchar int vertex_indices`` (as VOCASET's FLAME_sample.ply and FaceFormer's BIWI.ply).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    vertices = np.ascontiguousarray(vertices, dtype="<f4").reshape(-1, 3)
    faces = np.asarray(faces, dtype="<i4").reshape(-1, 3)
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(vertices)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    records = np.zeros(len(faces), dtype=[("n", "u1"), ("idx", "<i4", (3,))])
    records["n"] = 3
    records["idx"] = faces
    with open(path, "wb") as fh:
        fh.write(header.encode("ascii"))
        fh.write(vertices.tobytes())
        fh.write(records.tobytes())


def triangle_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Areas of the triangles ``faces`` over ``vertices`` of shape (..., V, 3); returns (..., F)."""
    a = vertices[..., faces[:, 0], :]
    b = vertices[..., faces[:, 1], :]
    c = vertices[..., faces[:, 2], :]
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=-1)


def surface_area(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Total surface area per mesh for vertices of shape (..., V, 3) (float64)."""
    return triangle_areas(np.asarray(vertices, dtype=np.float64), faces).sum(axis=-1)


__all__ = ["MESH_SUFFIXES", "read_mesh", "read_obj", "read_ply", "surface_area", "triangle_areas", "write_obj", "write_ply"]
