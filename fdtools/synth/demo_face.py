"""The demo's face: the real BIWI topology decimated to a CPU-sized mesh, in correspondence with it.

``biwi_demo_face.npz`` (shipped) holds the decimation, made once with MeshLab's quadric edge collapse
without moving any vertex: ``vertex_ids`` (each kept vertex's index in the 23370-vertex
``topology/BIWI.ply`` of the shared data folder), ``faces`` (the decimated triangles, over the kept
vertices) and the sha256 of the BIWI.ply it was made from. Only indices are shipped; the positions
are read from the shared BIWI.ply, and the published BIWI regions (``lve.txt``, ``fdd.txt``) carry over
through ``vertex_ids``, so the demo's lips are real BIWI lip vertices.

Without the shared data folder the demo falls back to the procedural face of the same vertex count
(:func:`fdtools.synth.face_model.procedural_face_model`). Rebuild the file (needs pymeshlab, the
``mesh`` extra) with ``python -m fdtools.synth.demo_face``.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from fdtools.synth.face_model import FaceModel, build_face_model, shared_data_dir

DEMO_FACE_FILE = Path(__file__).resolve().parent / "biwi_demo_face.npz"
DEMO_FACE_VERTICES = 680  # len(vertex_ids) in DEMO_FACE_FILE; pipelines/biwi-demo.yaml uses this count
TARGET_FACES = 1000


def biwi_topology_file() -> Path | None:
    """The shared BIWI.ply, or None when the shared data folder (or the file) is absent."""
    shared = shared_data_dir()
    path = shared / "topology" / "BIWI.ply" if shared is not None else None
    return path if path is not None and path.is_file() else None


def load_demo_face_map() -> dict[str, np.ndarray | str]:
    with np.load(DEMO_FACE_FILE) as data:
        return {"vertex_ids": data["vertex_ids"].astype(np.int64), "faces": data["faces"].astype(np.int64),
                "source_sha256": str(data["source_sha256"])}


def demo_face_model() -> FaceModel | None:
    """The decimated BIWI face with the BIWI lip, upper-face and neck regions; None without the shared BIWI.ply."""
    from fdtools.formats.meshes import read_mesh
    from fdtools.formats.regions import read_region_file

    topology = biwi_topology_file()
    if topology is None:
        return None
    face_map = load_demo_face_map()
    if hashlib.sha256(topology.read_bytes()).hexdigest() != face_map["source_sha256"]:
        raise ValueError(f"{topology}: not the BIWI.ply {DEMO_FACE_FILE.name} was decimated from (sha256 differs)")
    vertices, _ = read_mesh(topology, need_faces=False)
    ids = face_map["vertex_ids"]
    position = {int(original): kept for kept, original in enumerate(ids)}

    def kept(region: str) -> np.ndarray | None:
        path = topology.parents[1] / "regions" / "biwi" / region
        if not path.is_file():
            return None
        indices = read_region_file(path, len(vertices)).indices
        return np.array(sorted(position[int(i)] for i in indices if int(i) in position), dtype=np.int64)

    return build_face_model(vertices[ids], face_map["faces"], lips=kept("lve.txt"), upper_face=kept("fdd.txt"), neck=kept("neck.txt"))


def decimate_biwi(topology: Path, target_faces: int = TARGET_FACES) -> dict[str, np.ndarray | str]:
    """Decimate BIWI.ply with MeshLab's quadric edge collapse, every kept vertex left where it was,
    and map each kept vertex back to its index in the full mesh."""
    from scipy.spatial import cKDTree

    from fdtools.formats.geodesic_regions import _pymeshlab
    from fdtools.formats.meshes import read_mesh

    pymeshlab = _pymeshlab()
    vertices, faces = read_mesh(topology, need_faces=True)
    assert faces is not None
    meshes = pymeshlab.MeshSet()
    meshes.add_mesh(pymeshlab.Mesh(vertex_matrix=vertices.astype(np.float64), face_matrix=faces.astype(np.int32)))
    # optimalplacement=False collapses each edge onto one of its ends, so no vertex moves
    meshes.meshing_decimation_quadric_edge_collapse(targetfacenum=target_faces, optimalplacement=False, preserveboundary=False,
                                                    preservenormal=True, preservetopology=True, planarquadric=True,
                                                    qualitythr=0.5, autoclean=True)
    meshes.meshing_remove_unreferenced_vertices()
    mesh = meshes.current_mesh()
    distance, ids = cKDTree(vertices.astype(np.float64)).query(mesh.vertex_matrix())
    if float(distance.max()) > 1e-6 or len(np.unique(ids)) != len(ids):
        raise ValueError(f"{topology}: the decimation moved or merged vertices (max offset {float(distance.max()):.3g})")
    return {"vertex_ids": ids.astype(np.int32), "faces": mesh.face_matrix().astype(np.int32),
            "source_sha256": hashlib.sha256(Path(topology).read_bytes()).hexdigest()}


def main() -> None:
    topology = biwi_topology_file()
    if topology is None:
        raise SystemExit("no shared BIWI.ply: set FDTOOLS_SHARED_DATA to the shared data folder")
    face_map = decimate_biwi(topology)
    np.savez_compressed(DEMO_FACE_FILE, **face_map)
    print(f"wrote {DEMO_FACE_FILE}: {len(face_map['vertex_ids'])} vertices, {len(face_map['faces'])} triangles")


if __name__ == "__main__":
    main()
