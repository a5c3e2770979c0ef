"""Region sets on a user's own template (``fdtools regions``), from a few landmark vertices.

A region is every vertex within a geodesic radius of its landmarks (distance along the surface,
computed by MeshLab through pymeshlab), so the lips of an open mouth do not pull in the chin the
way a Euclidean ball would. Radii are fractions of the template's bounding-box diagonal, so they
do not depend on its units. The result is written as the published index files (``lve.txt`` for
the lips, ``fdd.txt`` for the upper face, ``neck.txt``) that ``fdtools ingest ... --regions DIR``
and the lip/upper-face metrics read.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fdtools.errors import ConfigError
from fdtools.formats.regions import INDEX_FILES, write_region_file

REGION_FILES = {region: file_name for file_name, region in INDEX_FILES.items()}  # lips -> lve.txt, ...
DEFAULT_RADIUS = 0.1


def _pymeshlab():
    try:
        import pymeshlab
    except ImportError:
        raise ConfigError("geodesic regions need pymeshlab: pip install 'fdtools[mesh]'") from None
    return pymeshlab


def _component_of(n_vertices: int, faces: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """Vertices connected to any source through mesh edges (MeshLab reports 0 for unreached ones)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n_vertices, n_vertices))
    _, labels = connected_components(graph, directed=False)
    return np.isin(labels, labels[sources])


def geodesic_distances(vertices: np.ndarray, faces: np.ndarray, sources: list[int] | np.ndarray) -> np.ndarray:
    """Geodesic distance ``(V,)`` from the nearest of vertex ids ``sources``; inf where unreachable."""
    pymeshlab = _pymeshlab()
    vertices = np.asarray(vertices, np.float64)
    faces = np.asarray(faces, np.int32)
    sources = np.unique(np.asarray(sources, np.int64))
    mesh_set = pymeshlab.MeshSet()
    mesh_set.add_mesh(pymeshlab.Mesh(vertex_matrix=vertices, face_matrix=faces))
    mesh_set.compute_selection_by_condition_per_vertex(condselect="||".join(f"(vi=={int(i)})" for i in sources))
    mesh_set.compute_scalar_by_geodesic_distance_from_selection_per_vertex()
    mesh = mesh_set.current_mesh()
    if mesh.vertex_number() != len(vertices) or not np.array_equal(mesh.vertex_matrix(), vertices):
        raise ConfigError("MeshLab changed the template's vertices (order or count); cannot map distances back")
    distances = np.asarray(mesh.vertex_scalar_array(), np.float64).copy()
    distances[~_component_of(len(vertices), faces.astype(np.int64), sources)] = np.inf
    return distances


def derive_regions(vertices: np.ndarray, faces: np.ndarray, landmarks: dict[str, list[int]],
                   radii: dict[str, float] | None = None, where: str = "template") -> dict[str, np.ndarray]:
    """Region name -> sorted vertex ids within ``radii[name]`` (fraction of the bounding-box diagonal,
    default 0.1) of that region's landmark vertex ids."""
    radii = radii or {}
    n = len(vertices)
    diagonal = float(np.linalg.norm(np.ptp(np.asarray(vertices, np.float64), axis=0)))
    regions: dict[str, np.ndarray] = {}
    for name, ids in landmarks.items():
        if name not in REGION_FILES:
            raise ConfigError(f"unknown region {name!r}; known: {', '.join(REGION_FILES)}")
        ids_array = np.asarray(ids, np.int64)
        if not len(ids_array) or ids_array.min() < 0 or ids_array.max() >= n:
            raise ConfigError(f"{where}: {name} landmarks must be vertex ids in 0..{n - 1}, got {list(ids)}")
        radius = float(radii.get(name, DEFAULT_RADIUS))
        if not 0 < radius <= 2:
            raise ConfigError(f"{name} radius must be in (0, 2] (a fraction of the bounding-box diagonal), got {radius}")
        distances = geodesic_distances(vertices, faces, ids_array)
        regions[name] = np.flatnonzero(distances <= radius * diagonal).astype(np.int64)
    return regions


def write_regions(out: str | Path, regions: dict[str, np.ndarray]) -> list[Path]:
    """Write each region as its published index file under ``out``; returns the files written."""
    out = Path(out)
    written = []
    for name, indices in regions.items():
        path = out / REGION_FILES[name]
        write_region_file(path, indices)
        written.append(path)
    return written
