"""`fdtools view`: the API over a real store, and the page in a real (headless Chromium) browser."""

from __future__ import annotations

import io
import json
import socket
import tempfile
import urllib.error
import urllib.request

import numpy as np
import pytest

from fdtools import open_store
from fdtools.view.server import MAX_WINDOW_FRAMES
from tests.consumers import CHROMIUM, CHROMIUM_FLAGS, running_viewer
from tests.viz_data import build_ground_truth, build_predictions



@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    root = tmp_path_factory.mktemp("view")
    gt = build_ground_truth(root)
    pred, names = build_predictions(gt, root)
    return gt, pred, names


@pytest.fixture
def viewer(stores):
    gt, pred, _ = stores
    with running_viewer([gt, pred]) as server:
        yield server


def _get(url, headers=None):
    with urllib.request.urlopen(urllib.request.Request(url, headers=headers or {}), timeout=10) as answer:
        return answer.status, dict(answer.headers), answer.read()


def test_server_binds_loopback_only(viewer):
    assert viewer.server_address[0] == "127.0.0.1"
    assert viewer.url.startswith("http://127.0.0.1:")


def test_catalog_frames_and_ranged_audio(viewer, stores):
    gt, _, names = stores
    status, _, body = _get(viewer.url + "api/catalog")
    catalog = json.loads(body)
    main, pred = catalog["stores"]
    assert [d["name"] for d in main["datasets"]] == ["biwi", "beat"]
    biwi = main["datasets"][0]
    assert [s["name"] for s in biwi["sequences"]] == open_store(gt)["biwi"].sequences
    assert [s["name"] for s in pred["datasets"][0]["sequences"]] == list(names.values())
    beat = main["datasets"][1]
    assert set(beat["preview_groups"]) == {"mouth", "upper_face"}
    seq = open_store(gt)["biwi"].sequence(biwi["sequences"][0]["name"])
    q = f"dataset=biwi&sequence={seq.name}"
    _, headers, body = _get(viewer.url + f"api/frames?{q}&start=5&stop=17")
    window = np.frombuffer(body, "<f4").reshape(-1, seq.dataset.n_channels)
    assert (headers["X-Start"], headers["X-Stop"]) == ("5", "17")
    assert np.array_equal(window, seq.read_frames(5, 17))
    _, headers, body = _get(viewer.url + f"api/frames?{q}&start=0&stop=1000000")  # clipped to the sequence and the window cap
    assert int(headers["X-Stop"]) == min(seq.n_frames, MAX_WINDOW_FRAMES)
    import soundfile as sf

    _, headers, whole = _get(viewer.url + f"api/audio?{q}")
    samples, rate = sf.read(io.BytesIO(whole), dtype="float32")
    assert rate == 16000 and len(samples) == seq.n_samples
    assert np.abs(samples - seq.audio).max() < 1e-3
    status, headers, part = _get(viewer.url + f"api/audio?{q}", {"Range": "bytes=1000-1999"})
    assert status == 206 and headers["Content-Range"] == f"bytes 1000-1999/{len(whole)}" and part == whole[1000:2000]


def test_api_errors_are_json(viewer):
    for path, status in (("api/frames?dataset=biwi&sequence=nope&start=0&stop=1", 404), ("api/frames?dataset=biwi", 400),
                         ("static/../server.py", 404), ("api/faces?dataset=beat", 404), ("nowhere", 404)):
        with pytest.raises(urllib.error.HTTPError) as err:
            _get(viewer.url + path)
        assert err.value.code == status
        assert "error" in json.loads(err.value.read())


def test_cli_reports_a_busy_port(stores):
    gt, _, _ = stores
    import subprocess
    import sys

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        proc = subprocess.run([sys.executable, "-c", "from fdtools.cli import main; main()", "view", str(gt), "--port", str(port)],
                              capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1 and "cannot listen on 127.0.0.1" in proc.stderr


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="no chromium browser installed (Debian package 'chromium')")
def test_page_plays_in_headless_chromium(viewer, stores, tmp_path):
    playwright_api = pytest.importorskip("playwright.sync_api")
    gt, _, names = stores
    ds = open_store(gt)["biwi"]
    first = ds.sequences[0]
    errors: list[str] = []
    with playwright_api.sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(tempfile.mkdtemp(dir=tmp_path), executable_path=CHROMIUM, headless=True,
                                                        args=CHROMIUM_FLAGS, viewport={"width": 1000, "height": 640}, timeout=60_000)
        try:
            page = context.new_page()
            page.set_default_timeout(30_000)
            page.on("pageerror", lambda err: errors.append(str(err)))
            page.goto(viewer.url)
            page.wait_for_selector("#sequences li")
            listed = [li.get_attribute("data-name") for li in page.query_selector_all("#sequences li")]
            assert listed == ds.sequences
            page.click(f"#sequences li[data-name='{first}']")
            page.wait_for_function("fdview.state().ready && fdview.state().shownFrame === 0")
            state = page.evaluate("fdview.state()")
            # the prediction of this sentence was picked to stand beside the ground truth
            assert [s["label"] for s in state["sources"]] == [first, f"pred:{names[first]}"]
            page.click("#play")
            page.wait_for_function("fdview.state().frame >= 8 && fdview.state().shownFrame >= 8")
            assert page.evaluate("fdview.state().usingAudioClock")  # the audio element drives playback
            page.click("#play")  # pause
            page.wait_for_function("!fdview.state().playing")
            state = page.evaluate("fdview.state()")
            assert not state["playing"] and 8 <= state["frame"] < state["nFrames"]
            assert state["audioTime"] > 0
            assert abs(state["audioTime"] * ds.fps - state["frame"]) <= 3  # the frame follows the audio clock
            assert all(s["loadedWindows"] >= 1 for s in state["sources"])
            # scrubbing moves the playhead and the audio together
            page.evaluate("fdview.seek(30)")
            page.wait_for_function("fdview.state().shownFrame === 30")
            assert abs(page.evaluate("fdview.state().audioTime") - 30 / ds.fps) < 0.05
            page.locator("#scrub").focus()
            page.keyboard.press("ArrowRight")  # one frame on
            page.wait_for_function("fdview.state().shownFrame === 31")
            page.keyboard.press("Space")
            page.wait_for_function("fdview.state().playing")
            page.keyboard.press("Space")
            page.wait_for_function("!fdview.state().playing")
            shot = tmp_path / "viewer.png"
            page.locator("#stage").screenshot(path=str(shot))
            # rig data plays as curves (and the ARKit face) on the 2-D canvas
            page.select_option("#dataset", "beat")
            rig_name = open_store(gt)["beat"].sequences[0]
            page.click(f"#sequences li[data-name='{rig_name}']")
            page.wait_for_function(f"fdview.state().ready && fdview.state().sequence === '{rig_name}'")
            page.evaluate("fdview.seek(60)")
            page.wait_for_function("fdview.state().shownFrame === 60")
            rig_shot = tmp_path / "rig.png"
            page.locator("#stage").screenshot(path=str(rig_shot))
        finally:
            context.close()
    assert not errors, errors
    import matplotlib.image

    pixels = (matplotlib.image.imread(shot)[..., :3] * 255).astype(np.uint8)
    shaded = (pixels < 245).any(axis=2)
    assert shaded.mean() > 0.05  # the meshes cover part of the stage
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 50  # shading, not a flat fill
    rig = (matplotlib.image.imread(rig_shot)[..., :3] * 255).astype(np.uint8)
    cursor = (rig[..., 0] > 180) & (rig[..., 1] < 80) & (rig[..., 2] < 80)
    assert cursor.sum(axis=0).max() > 100  # the red playhead spans a plot
