"""glTF exports in the tools that play them: three.js (GLTFLoader in headless Chromium), the Khronos
glTF validator and Blender (headless). Each check skips cleanly where its tool is not installed."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from fdtools import open_store
from fdtools.export import export_dataset
from fdtools.formats.base import DatasetDescription, SourceSequence
from fdtools.store import DatasetWriter
from tests.consumers import gltf_validator, probe_in_threejs
from tests.store_factory import one_rig_sequence
from tests.test_export import gltf_arrays, write_two_mesh_model

LONG_FRAMES, LONG_FPS, GRID = 3000, 30.0, 24


def grid_face(size: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """A GRID x GRID vertex sheet (``size`` store units across) and its triangles."""
    u, v = np.meshgrid(np.linspace(-size / 2, size / 2, GRID), np.linspace(-size / 2, size / 2, GRID))
    vertices = np.stack([u.ravel(), v.ravel(), np.zeros(u.size)], 1).astype(np.float32)
    quads = [(r * GRID + c, r * GRID + c + 1, (r + 1) * GRID + c, (r + 1) * GRID + c + 1) for r in range(GRID - 1) for c in range(GRID - 1)]
    faces = np.array([f for a, b, c, d in quads for f in ((a, b, c), (b, d, c))], np.int64)
    return vertices, faces


def speaking_sheet(n_frames: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Template, faces and a clip of smooth face-like motion: a jaw drop of the lower half, a blink
    band, a travelling ripple and a squash that grows with the square of the jaw."""
    template, faces = grid_face()
    t = np.arange(n_frames) / LONG_FPS
    x, y = template[:, 0], template[:, 1]
    jaw = np.clip(0.5 + 0.5 * np.sin(2 * np.pi * 3.1 * t) * np.sin(2 * np.pi * 0.37 * t), 0, 1)
    blink = np.exp(-(((t % 3.7) - 1.0) / 0.05) ** 2)
    lower, band = np.clip(-y / 0.1, 0, 1), np.exp(-((y - 0.05) / 0.02) ** 2)
    frames = np.repeat(template[None], n_frames, axis=0).astype(np.float64)
    frames[:, :, 1] -= 0.02 * jaw[:, None] * lower[None]
    frames[:, :, 2] += 0.004 * blink[:, None] * band[None]
    phase = 2 * np.pi * 0.8 * t
    frames[:, :, 2] += 0.002 * (np.sin(40 * x)[None] * np.cos(phase)[:, None] + np.cos(40 * x)[None] * np.sin(phase)[:, None])
    frames[:, :, 0] *= 1 + 0.05 * (jaw ** 2)[:, None] * lower[None]
    return template, faces, frames.astype(np.float32)


@pytest.fixture(scope="module")
def long_clip_store(tmp_path_factory) -> Path:
    template, faces, frames = speaking_sheet(LONG_FRAMES)
    desc = DatasetDescription(kind="vertex", fps=LONG_FPS, units="m", source_format="toy", n_vertices=len(template), faces=faces,
                              topology_id="sheet", templates={"S1": template})
    store = tmp_path_factory.mktemp("long") / "long.zarr"
    with DatasetWriter(store, "sheet", desc, provenance={"command": "test"}, resume_key="long") as writer:
        writer.add(SourceSequence(name="S1_long", subject="S1", frames=frames.reshape(LONG_FRAMES, -1), fps=LONG_FPS,
                                  source_file="src/long.bin", source_sha256="0" * 64))
    return store


def validate(path: Path) -> dict:
    validator = gltf_validator()
    if validator is None:
        pytest.skip("the Khronos glTF validator (node + npm gltf-validator, `make node-deps`) is not installed")
    result = subprocess.run([*validator, str(path)], capture_output=True, text=True, timeout=180)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)["issues"]


@pytest.mark.slow
def test_3000_frame_vertex_glb_is_linear_in_size_valid_and_deforms_in_threejs_as_stored(long_clip_store, tmp_path):
    ds = open_store(long_clip_store)["sheet"]
    seq = ds.sequence("S1_long")
    out = tmp_path / "glb"
    export_dataset(ds, "glb", out)
    glb = out / "S1_long.glb"
    doc, read = gltf_arrays(glb)
    record = doc.animations[0].extras
    n_targets = record["morph_targets"]
    assert 3 <= n_targets <= 16  # a handful of directions holds the clip, not one target per frame
    n_vertices = GRID * GRID
    # linear in frames: the mesh, its targets (positions + normals) and T x (K + 1) animation floats
    floats = n_vertices * 3 * (2 + 2 * n_targets) + LONG_FRAMES * (n_targets + 1)
    assert glb.stat().st_size < 4 * floats + 4 * 3 * len(ds.faces) + 8192
    issues = validate(glb)
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"]

    widest = int(np.abs(seq.vertices - seq.template).max(axis=(1, 2)).argmax())  # drawn on the GPU: the last time asked
    frames = [0, 1, 777, 1500, 2345, LONG_FRAMES - 1, widest]
    vertices = list(range(0, n_vertices, 7)) + [n_vertices - 1]
    result = probe_in_threejs(out, glb.name, [k / LONG_FPS for k in frames], vertices, tmp_path)
    assert result["animations"] == ["S1_long"] and result["morphTargets"] == n_targets
    assert result["duration"] == pytest.approx((LONG_FRAMES - 1) / LONG_FPS, abs=1e-4)
    shown = np.array(result["positions"]).reshape(len(frames), len(vertices), 3)
    stored = seq.vertices[frames][:, vertices]
    error = np.linalg.norm(shown - stored, axis=2).max()
    # the basis's stated bound, plus float32 rounding of the key times and the sums three.js does
    assert error <= record["tolerance"] + 1e-6, (error, record)
    assert result["glErrors"] == 0 and 500 < result["coveredPixels"] < 96 * 96
    assert result["changedPixels"] > 0.01 * result["coveredPixels"], result  # the GPU draws the deformation (past 2048 targets three.js drew none)


@pytest.mark.slow
def test_glb_on_a_model_plays_our_clip_first_in_threejs_and_validates(tmp_path):
    store = tmp_path / "rig.zarr"
    ds, seq = one_rig_sequence(store)
    model = write_two_mesh_model(tmp_path / "avatar.glb", own_animations=("Idle", "Blink"))
    out = tmp_path / "out"
    export_dataset(ds, "glb", out, options={"model": model})
    glb = out / f"{seq.name}.glb"
    issues = validate(glb)
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"]
    frames = [0, 5, seq.n_frames - 1]
    result = probe_in_threejs(out, glb.name, [k / ds.fps for k in frames], [0, 1, 2], tmp_path)
    assert result["animations"] == [seq.name, "Idle", "Blink"]
    # the first mesh (Head: Jaw_Open, EyeBlink_L, Tongue_Curl, each moving every vertex by 0.1) follows our channels
    shown = np.array(result["positions"]).reshape(len(frames), 3, 3)
    base = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    weights = seq.frames[frames][:, [0, 1]].sum(axis=1)  # jawOpen + eyeBlinkLeft
    assert np.allclose(shown, base[None] + 0.1 * weights[:, None, None], atol=1e-5)
