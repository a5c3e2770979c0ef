"""The real consumers of exported files, for tests: the Khronos glTF validator, three.js in headless
Chromium, Blender. Each helper returns None (or the test skips) where its tool is not installed."""

from __future__ import annotations

import functools
import http.server
import json
import os
import shutil
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

REPO_ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--autoplay-policy=no-user-gesture-required",
                  "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
BLENDER = shutil.which("blender")


def _node_roots() -> list[Path]:
    """Where npm packages may be: the checkout's .node/ (`make node-deps`), then NODE_PATH."""
    extra = [Path(p) for p in os.environ.get("NODE_PATH", "").split(os.pathsep) if p]
    return [REPO_ROOT / ".node" / "node_modules", *extra]


def gltf_validator() -> list[str] | None:
    """A node command running the Khronos glTF validator (npm ``gltf-validator``) on argv[1], or None."""
    node = shutil.which("node")
    if node is None:
        return None
    script = ("const v=require('gltf-validator');const fs=require('fs');"
              "v.validateBytes(new Uint8Array(fs.readFileSync(process.argv[1]))).then(r=>{console.log(JSON.stringify(r))})"
              ".catch(e=>{console.error(String(e));process.exit(2)});")
    for root in _node_roots():
        if (root / "gltf-validator").is_dir():
            return [node, "-e", f"module.paths.unshift({json.dumps(str(root))});" + script]
    return None


def three_package() -> Path | None:
    """The npm ``three`` package with its GLTFLoader (`make node-deps`), or None."""
    for root in _node_roots():
        if (root / "three" / "examples" / "jsm" / "loaders" / "GLTFLoader.js").is_file():
            return root / "three"
    return None


PROBE_PAGE = """<!doctype html><meta charset="utf-8"><title>fdtools glTF probe</title><link rel="icon" href="data:,">
<script type="importmap">{"imports": {"three": "/three/build/three.module.js"}}</script>
<script type="module">
import * as THREE from "three";
import { GLTFLoader } from "/three/examples/jsm/loaders/GLTFLoader.js";
// load a glTF as an app would, play its first animation with an AnimationMixer and report, per asked
// time, the positions three.js deforms the first mesh to (Mesh.getVertexPosition: morph targets applied)
window.probe = async (url, times, vertices) => {
  const gltf = await new GLTFLoader().loadAsync(url);
  let mesh = null;
  gltf.scene.traverse((o) => { if (o.isMesh && !mesh && o.morphTargetInfluences) mesh = o; });
  const mixer = new THREE.AnimationMixer(gltf.scene);
  if (gltf.animations.length) {  // played once and held at its end: a looping action wraps its last key to time 0
    const action = mixer.clipAction(gltf.animations[0]);
    action.setLoop(THREE.LoopOnce, 1);
    action.clampWhenFinished = true;
    action.play();
  }
  const v = new THREE.Vector3();
  const positions = [];
  for (const t of times) {
    mixer.setTime(t);
    const row = [];
    for (const i of vertices) { mesh.getVertexPosition(i, v); row.push(v.x, v.y, v.z); }
    positions.push(row);
  }
  // and on the GPU: the same mesh drawn at the last time asked and with every influence at 0 must differ
  const renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
  renderer.setSize(96, 96);
  renderer.setClearColor(0x000000, 0);  // background: alpha 0, so covered pixels are the mesh's
  const scene = new THREE.Scene();
  scene.add(gltf.scene);
  mesh.material = new THREE.MeshNormalMaterial();
  const box = new THREE.Box3().setFromObject(gltf.scene);
  const center = box.getCenter(new THREE.Vector3());
  const size = box.getSize(new THREE.Vector3()).length();
  const camera = new THREE.PerspectiveCamera(40, 1, size / 100, size * 10);
  camera.position.copy(center).add(new THREE.Vector3(0.3 * size, 0.2 * size, 1.5 * size));
  camera.lookAt(center);
  const target = new THREE.WebGLRenderTarget(96, 96);
  const draw = () => { renderer.setRenderTarget(target); renderer.render(scene, camera);
    const px = new Uint8Array(96 * 96 * 4); renderer.readRenderTargetPixels(target, 0, 0, 96, 96, px); return px; };
  const deformed = draw();
  const saved = mesh.morphTargetInfluences.slice();
  mixer.stopAllAction();
  mesh.morphTargetInfluences.fill(0);
  const rest = draw();
  let changed = 0, covered = 0;
  for (let p = 0; p < deformed.length; p += 4) {
    if (deformed[p + 3] > 0) covered++;
    if (Math.abs(deformed[p] - rest[p]) + Math.abs(deformed[p + 1] - rest[p + 1]) + Math.abs(deformed[p + 2] - rest[p + 2]) > 24) changed++;
  }
  return { animations: gltf.animations.map((a) => a.name), duration: gltf.animations.length ? gltf.animations[0].duration : 0,
           morphTargets: saved.length, positions, changedPixels: changed, coveredPixels: covered, glErrors: renderer.getContext().getError() };
};
window.probeReady = true;
</script>
"""


@contextmanager
def served(folder: Path) -> Iterator[str]:
    """Serve ``folder`` on 127.0.0.1 (a random port) for the browser; yields the base URL."""
    handler = functools.partial(_QuietHandler, directory=str(folder))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=10)


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args: Any) -> None:
        pass


def probe_in_threejs(folder: Path, glb_name: str, times: list[float], vertices: list[int], tmp_path: Path) -> dict[str, Any]:
    """Load ``folder/glb_name`` in three.js (GLTFLoader) in headless Chromium and run ``window.probe``; skips when absent."""
    import tempfile

    import pytest

    three = three_package()
    if CHROMIUM is None or three is None:
        pytest.skip("three.js in headless Chromium needs the Debian chromium package and npm three (`make system-deps`)")
    playwright_api = pytest.importorskip("playwright.sync_api")
    (folder / "three").symlink_to(three, target_is_directory=True)
    (folder / "probe.html").write_text(PROBE_PAGE, encoding="utf-8")
    errors: list[str] = []
    with served(folder) as url, playwright_api.sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(tempfile.mkdtemp(dir=tmp_path), executable_path=CHROMIUM, headless=True,
                                                        args=CHROMIUM_FLAGS, timeout=60_000)
        try:
            page = context.new_page()
            page.set_default_timeout(120_000)
            page.on("pageerror", lambda err: errors.append(str(err)))
            page.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" else None)
            page.goto(url + "probe.html")
            page.wait_for_function("window.probeReady === true")
            result = page.evaluate("([u, t, v]) => window.probe(u, t, v)", [url + glb_name, times, vertices])
        finally:
            context.close()
    assert not errors, errors
    return result


@contextmanager
def running_viewer(stores: list, **options: Any) -> Iterator[Any]:
    """``fdtools view``'s server on ``stores`` in a thread, shut down (and its thread ended) after the block."""
    from fdtools.view.server import start_viewer

    server, thread = start_viewer(stores, **options)
    try:
        yield server
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=10)
        assert not thread.is_alive()
