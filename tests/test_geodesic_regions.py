"""`fdtools regions`: geodesic region sets on a user's own template (pymeshlab)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from fdtools.cli import app
from fdtools.errors import ConfigError

pytest.importorskip("pymeshlab")
from fdtools.formats.geodesic_regions import derive_regions, geodesic_distances  # noqa: E402

runner = CliRunner()


def grid(n: int, fold: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """An n x n grid on [0, 1]^2; ``fold`` bends it into a U (x in [0, 0.5] and its mirror, stacked in z)."""
    xs, ys = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    vertices = np.stack([xs.ravel(), ys.ravel(), np.zeros(n * n)], axis=1)
    if fold:
        right = vertices[:, 0] > 0.5
        vertices[right, 2] = 0.1
        vertices[right, 0] = 1.0 - vertices[right, 0]
    quads = [(i * n + j, i * n + j + 1, (i + 1) * n + j, (i + 1) * n + j + 1) for i in range(n - 1) for j in range(n - 1)]
    faces = np.array([f for a, b, c, d in quads for f in ((a, b, c), (b, d, c))], np.int64)
    return vertices, faces


def test_on_a_plane_geodesic_distance_is_euclidean():
    vertices, faces = grid(21)
    source = 10 * 21 + 10  # the centre
    distances = geodesic_distances(vertices, faces, [source])
    euclidean = np.linalg.norm(vertices - vertices[source], axis=1)
    assert distances[source] == 0 and np.all(distances >= euclidean - 1e-9)
    assert np.max(distances - euclidean) < 0.05 * euclidean.max()


def test_distances_follow_the_surface_and_stop_at_its_edge():
    vertices, faces = grid(21, fold=True)
    source = 0  # x = 0 on the lower sheet; the vertex above it (x = 1 before folding) is 0.1 away in space
    above = 20
    assert np.linalg.norm(vertices[above] - vertices[source]) == pytest.approx(0.1)
    assert geodesic_distances(vertices, faces, [source])[above] > 0.9  # along the sheet, not through the gap
    two = np.concatenate([vertices, vertices + [5.0, 0, 0]]), np.concatenate([faces, faces + len(vertices)])
    far = geodesic_distances(*two, [source])
    assert np.all(np.isinf(far[len(vertices):])) and np.all(np.isfinite(far[:len(vertices)]))


def test_region_grows_with_radius_and_bad_landmarks_are_named():
    vertices, faces = grid(21)
    small = derive_regions(vertices, faces, {"lips": [220]}, {"lips": 0.05})["lips"]
    large = derive_regions(vertices, faces, {"lips": [220]}, {"lips": 0.2})["lips"]
    assert 220 in small and set(small) < set(large)
    with pytest.raises(ConfigError, match="0..440"):
        derive_regions(vertices, faces, {"lips": [999]}, where="face.obj")


def test_regions_command_feeds_a_meshseq_ingest(tmp_path):
    from fdtools.store import open_store

    src = tmp_path / "src"
    assert runner.invoke(app, ["synth", "meshseq", str(src), "--subjects", "1", "--sentences", "1", "--seconds", "1", "--vertices", "400"]).exit_code == 0
    result = runner.invoke(app, ["regions", str(src / "template.obj"), "--out", str(tmp_path / "regions"), "--lips", "10,20@0.1",
                                 "--upper-face", "350", "--json"])
    assert result.exit_code == 0, result.output
    sizes = json.loads(result.stdout)["regions"]
    assert 0 < sizes["lips"] < 400 and 0 < sizes["upper_face"] < 400
    assert runner.invoke(app, ["ingest", "meshseq", str(src), "--out", str(tmp_path / "store.zarr"), "--regions", str(tmp_path / "regions")]).exit_code == 0
    regions = open_store(tmp_path / "store.zarr")["meshseq"].regions
    assert len(regions["lips"]) == sizes["lips"] and 10 in regions["lips"] and 350 in regions["upper_face"]
