"""`fdtools render`: mp4 files that decode, with the right frame count, fps and an audio stream."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from fdtools import open_store
from fdtools.cli import app
from fdtools.render import probe_video, render_sequence
from fdtools.render.mesh import CPUMeshRenderer, GLMeshRenderer, vertex_normals
from fdtools.render.rig import FaceProxy
from tests.viz_data import build_ground_truth, build_predictions


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    root = tmp_path_factory.mktemp("render")
    gt = build_ground_truth(root)
    pred, names = build_predictions(gt, root)
    return gt, pred, names


@pytest.fixture(scope="module")
def gl():
    """Skip mesh tests cleanly where no offscreen OpenGL exists (`make system-deps` installs Mesa EGL)."""
    from fdtools.errors import MissingDependencyError
    from fdtools.render.mesh import create_gl_context

    try:
        create_gl_context().release()
    except MissingDependencyError as err:
        pytest.skip(str(err))


def _decoded_frame(path, index):
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = reader.__next__()
    w, h = meta["size"]
    for i, raw in enumerate(reader):
        if i == index:
            reader.close()
            return np.frombuffer(raw, np.uint8).reshape(h, w, 3)
    raise AssertionError("frame not found")


def _draw(backend, gl_available, shading="flat"):
    from fdtools.synth.face_model import procedural_face

    vertices, faces = procedural_face(400)
    cls = {"cpu": CPUMeshRenderer, "gl": GLMeshRenderer}[backend]
    if backend == "gl":
        gl_available()
    with cls(faces, vertices, width=128, height=96, shading=shading) as renderer:
        return renderer.render(vertices), renderer.render(vertices, np.tile([1.0, 0.0, 0.0], (len(vertices), 1)))


@pytest.mark.parametrize("backend", ["cpu", "gl"])
def test_mesh_renderer_draws_the_mesh_in_the_middle(backend, request):
    image, red = _draw(backend, lambda: request.getfixturevalue("gl"))
    assert image.shape == (96, 128, 3) and image.dtype == np.uint8
    covered = (image < 250).any(axis=2)
    assert covered[48, 64] and not covered[0, 0]  # the camera frames the mesh; corners stay background
    assert 0.1 < covered.mean() < 0.95
    assert (red[covered][:, 0].astype(int) - red[covered][:, 1]).mean() > 50  # colours reach the pixels


@pytest.mark.parametrize("shading", ["flat", "smooth"])
def test_cpu_and_gl_renderers_agree(shading, gl):
    cpu, _ = _draw("cpu", None, shading)
    opengl, _ = _draw("gl", lambda: None, shading)
    assert np.abs(cpu.astype(int) - opengl).mean() < 2  # same camera, same lighting model; edges differ slightly


@pytest.mark.parametrize("shading", ["flat", "smooth"])
def test_cpu_renderer_draws_the_same_picture_on_any_number_of_threads(shading):
    """The rasteriser's bands and the per-vertex normal gather write disjoint pixels and vertices."""
    import numba

    from fdtools.synth.face_model import procedural_face

    vertices, faces = procedural_face(3000)
    rng = np.random.default_rng(0)
    moved = vertices + rng.normal(0, 2e-3, vertices.shape).astype(np.float32)  # overlapping faces: depth ties matter
    before = numba.get_num_threads()
    images = {}
    try:
        for threads in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(threads)
            with CPUMeshRenderer(faces, vertices, width=160, height=120, shading=shading) as renderer:
                images[threads] = renderer.render(moved)
    finally:
        numba.set_num_threads(before)
    first, *others = images.values()
    assert (first < 250).any(axis=2).mean() > 0.1
    assert all(np.array_equal(first, other) for other in others)
    if shading == "smooth":  # the compiled normals are the reference numpy ones, turned into the camera's frame
        renderer_normals = renderer._normals
        expected = vertex_normals(moved, faces) @ renderer.view[:3, :3].T
        assert np.abs(renderer_normals - expected).max() < 1e-5


def test_vertex_normals_point_along_the_face_normal():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], np.float32)
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    assert np.allclose(vertex_normals(vertices, faces), [[0, 0, 1]] * 4)


def test_vertex_render_with_prediction_and_error_colours(gl, stores, tmp_path):
    gt, pred, names = stores
    seq_name = open_store(gt)["biwi"].sequences[0]
    seq = open_store(gt)["biwi"].sequence(seq_name)
    out = tmp_path / "gt_vs_pred.mp4"
    # no NAME after the store: the prediction of this clip (`<clip>@<subject>#0`) is found by name
    summary = render_sequence(gt, seq_name, out, dataset="biwi", compare=[str(pred)], color="error", size=128)
    assert summary["sources"] == [seq_name, f"pred:{names[seq_name]}"]
    info = probe_video(out)
    assert info["video_codec"] == "h264" and info["audio_codec"] == "aac"
    assert info["frames"] == seq.n_frames == summary["frames"]
    assert info["fps"] == pytest.approx(seq.fps)
    assert (info["width"], info["height"]) == (256, 128)
    assert info["seconds"] == pytest.approx(seq.n_frames / seq.fps, abs=0.1)
    frame = _decoded_frame(out, 3).astype(int)
    left, right = frame[:, :128], frame[:, 128:]
    # ground truth is grey-shaded; the prediction panel carries the error colour map (not grey)
    assert np.abs(left[40:90, 40:90] - left[40:90, 40:90].mean(axis=2, keepdims=True)).mean() < 12
    assert np.abs(right[40:90, 40:90] - right[40:90, 40:90].mean(axis=2, keepdims=True)).mean() > 15
    assert not list(tmp_path.glob(".*partial*"))


def test_rig_render_cli_with_curves_and_face_proxy(stores, tmp_path):
    gt, _, _ = stores
    ds = open_store(gt)["beat"]
    name = ds.sequences[0]
    out = tmp_path / "rig.mp4"
    result = CliRunner().invoke(app, ["render", str(gt), "--sequence", name, "--out", str(out), "--seconds", "1", "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    info = probe_video(out)
    assert info["frames"] == summary["frames"] == round(ds.fps)
    assert info["audio_codec"] == "aac" and info["fps"] == pytest.approx(ds.fps)
    first, last = _decoded_frame(out, 0).astype(int), _decoded_frame(out, info["frames"] - 1).astype(int)
    red = lambda f: (f[..., 0] > 180) & (f[..., 1] < 90) & (f[..., 2] < 90)  # noqa: E731 - the cursor colour
    only_first, only_last = red(first) & ~red(last), red(last) & ~red(first)
    # the cursor is a full-height red line: columns red over most of an axes' height in one frame only
    col_first = np.nonzero(only_first.sum(axis=0) > 100)[0]
    col_last = np.nonzero(only_last.sum(axis=0) > 100)[0]
    assert col_first.size and col_last.size and col_last.min() > col_first.max() + 100  # the cursor moved right


def _decoded_audio(path) -> np.ndarray:
    """The mp4's audio as 16 kHz mono float32, placed on its timestamps (a late stream starts with silence)."""
    from fdtools.render.video import ffmpeg_exe

    raw = subprocess.run([ffmpeg_exe(), "-v", "error", "-i", str(path), "-vn", "-af", "aresample=async=1:first_pts=0", "-ac", "1",
                          "-ar", "16000", "-f", "f32le", "-"], capture_output=True, check=True).stdout
    return np.frombuffer(raw, np.float32)


def test_rendered_audio_is_in_sync_with_the_frames(tmp_path):
    """A tone burst at 1.30 s of the sequence, rendered from 1.0 s, must sound at 0.30 s of the video."""
    from fdtools.formats.base import SourceSequence
    from fdtools.rigs.arkit import ARKIT_51
    from fdtools.store import DatasetWriter
    from tests.store_factory import rig_description

    desc = rig_description(names=ARKIT_51)
    rate, seconds = 16000, 2.0
    t = np.arange(int(seconds * rate)) / rate
    audio = np.where((t >= 1.3) & (t < 1.35), 0.5 * np.sin(2 * np.pi * 1000 * t), 0.0).astype(np.float32)
    n = int(seconds * desc.fps)
    with DatasetWriter(tmp_path / "s.zarr", "beat", desc, provenance={"command": "test"}) as writer:
        writer.add(SourceSequence(name="take", subject="s", frames=np.full((n, len(ARKIT_51)), 0.2, np.float32), fps=desc.fps,
                                  source_file="", source_sha256="", audio=audio, audio_source_rate=rate))
    out = tmp_path / "sync.mp4"
    render_sequence(tmp_path / "s.zarr", "take", out, start=1.0, seconds=0.8, size=128)
    sound = _decoded_audio(out)
    onset = np.flatnonzero(np.abs(sound) > 0.1)[0] / rate
    assert onset == pytest.approx(0.30, abs=0.01)  # within a third of a frame at 30 fps
    assert len(sound) / rate == pytest.approx(0.8, abs=0.05)


def test_face_proxy_opens_the_mouth():
    names = ["jawOpen", "eyeBlinkLeft", "eyeBlinkRight", "mouthClose"]
    proxy = FaceProxy(names, size=100)
    dark = lambda img: ((img[..., 0].astype(int) - img[..., 1] > 50) & (img[..., 1] < 60)).sum()  # noqa: E731 - mouth pixels
    assert dark(proxy.draw(np.array([1.0, 0, 0, 0]))) > 3 * dark(proxy.draw(np.zeros(4)))


def test_render_errors_are_one_line(stores, tmp_path):
    gt, pred, _ = stores
    seq = open_store(gt)["biwi"].sequences[0]
    out = str(tmp_path / "x.mp4")
    cases = [
        (["--sequence", "nope"], "no dataset has a sequence 'nope'"),
        (["--dataset", "biwi", "--sequence", seq, "--color", "error"], "needs at least one --compare"),
        (["--dataset", "biwi", "--sequence", seq, "--compare", f"{pred}:missing"], "no sequence 'missing'"),
        (["--dataset", "beat", "--sequence", open_store(gt)["beat"].sequences[0], "--compare", f"{pred}:x"], "cannot be compared"),
    ]
    for args, message in cases:
        proc = subprocess.run([sys.executable, "-c", "from fdtools.cli import main; main()", "render", str(gt), "--out", out, *args],
                              capture_output=True, text=True)
        assert proc.returncode == 1 and message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert not list(tmp_path.iterdir())  # no output, not even a partial one


def test_dataset_previews_one_per_dataset_and_reused(stores, tmp_path):
    from fdtools.render.preview import write_dataset_previews

    gt, _, _ = stores
    messages: list[str] = []
    written = write_dataset_previews(gt, tmp_path, seconds=0.5, size=96, log=messages.append)
    assert set(written) == {"biwi", "beat"}
    for name, path in written.items():
        assert probe_video(path)["frames"] == round(0.5 * open_store(gt)[name].fps)
    again: list[str] = []
    assert write_dataset_previews(gt, tmp_path, log=again.append) == written and not again  # kept, not redone


def test_prediction_of_matches_sampled_clip_names():
    from types import SimpleNamespace

    from fdtools.render.preview import prediction_of

    names = ["F1_e010_cut@F1#0", "F1_e01_cut@F2#0", "F1_e01_cut@F1#1", "F1_e01_cut@F1#0", "F2_e01@F2#0"]
    ds = SimpleNamespace(sequences=names, _index={n: i for i, n in enumerate(names)})
    assert prediction_of(ds, "F1_e01", "F1") == "F1_e01_cut@F1#0"   # own subject, sample 0; not F1_e010
    assert prediction_of(ds, "F1_e01", "F9") == "F1_e01_cut@F1#0"   # any condition when the own one is absent
    assert prediction_of(ds, "F2_e01", "F2") == "F2_e01@F2#0"
    assert prediction_of(ds, "F3_e01", "F3") is None
