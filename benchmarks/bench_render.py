"""Benchmark: preview rendering speed at BIWI size (23370 vertices) on this machine's CPU.

Measured side by side in one run, on the same animated mesh, one 512x512 panel. The mesh is the real
BIWI topology (``../shared/data/topology/BIWI.ply``) when the shared data is there, else a procedural
face of the same size; it moves through the synthetic face model's smooth control fields (jaw, lips,
brows) driven by sinusoids, so its triangles stay as small as a real face's (per-vertex noise would
stretch every triangle over many pixels and measure a mesh no dataset has):
  * render only, per backend: the numba rasteriser ("cpu", 1x and 2x2 supersampling) and OpenGL through
    moderngl on EGL ("gl", Mesa llvmpipe, 4x MSAA), smooth shading (normals on the CPU) and flat;
  * render + H.264 encode through Mp4Writer (libx264 veryfast, crf 20, audio muxed) with the default
    backend, one panel and two side-by-side panels (ground truth vs a prediction).
Each frame is timed on its own; the median and the best frame are printed, since a shared machine's
load moves the median (the load average is printed too), and CPU time per frame over all threads.

Run:  .venv/bin/python benchmarks/bench_render.py [--vertices 23370] [--frames 60] [--size 512]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from fdtools.render.mesh import CPUMeshRenderer, GLMeshRenderer, mesh_renderer
from fdtools.render.video import Mp4Writer, probe_video
from fdtools.synth.face_model import face_model_for


def animated(model, n_frames: int) -> np.ndarray:
    """(T, V, 3) frames: every control field of ``model`` driven by its own slow sinusoid."""
    t = np.arange(n_frames) / 25.0
    controls = {name: 0.5 + 0.5 * np.sin(2 * np.pi * (0.6 + 0.37 * i) * t + i) for i, name in enumerate(model.fields)}
    return model.animate(model.vertices, controls)


def timed(step, frames) -> tuple[float, float, float]:
    """(median fps, best-frame fps, CPU ms per frame) of ``step`` over ``frames``."""
    step(frames[0])  # warm-up: JIT / shader compilation
    times = []
    cpu = time.process_time()
    for f in frames:
        began = time.perf_counter()
        step(f)
        times.append(time.perf_counter() - began)
    cpu = time.process_time() - cpu
    return 1 / statistics.median(times), 1 / min(times), 1000 * cpu / len(frames)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--vertices", type=int, default=23370)
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--size", type=int, default=512)
    args = parser.parse_args()
    model, source = face_model_for("biwi", args.vertices, 23370)
    template, faces = model.vertices.astype(np.float32), model.faces
    frames = animated(model, args.frames)
    print(f"mesh: {source}, {len(template)} vertices, {len(faces)} faces; {args.frames} frames; panel {args.size}x{args.size}; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    size = {"width": args.size, "height": args.size}
    backends = [("cpu 1x", lambda s: CPUMeshRenderer(faces, template, supersample=1, shading=s, **size)),
                ("cpu 2x2", lambda s: CPUMeshRenderer(faces, template, supersample=2, shading=s, **size)),
                ("gl msaa4", lambda s: GLMeshRenderer(faces, template, shading=s, **size))]
    for shading in ("smooth", "flat"):
        for label, make in backends:
            with make(shading) as renderer:
                median, best, cpu = timed(renderer.render, frames)
            print(f"render only  {label:8s} {shading:6s}: {median:6.1f} frames/s median, {best:6.1f} best frame, {cpu:5.0f} ms CPU/frame")
    audio = np.zeros(int(args.frames / 25 * 16000), np.float32)
    with tempfile.TemporaryDirectory() as tmp:
        for panels in (1, 2):
            out = Path(tmp) / f"bench{panels}.mp4"
            with mesh_renderer(faces, template, **size) as renderer:
                renderer.render(frames[0])
                began = time.perf_counter()
                with Mp4Writer(out, (args.size * panels, args.size), 25.0, audio=audio) as writer:
                    for f in frames:
                        writer.write(np.concatenate([renderer.render(f) for _ in range(panels)], axis=1))
                elapsed = time.perf_counter() - began
            info = probe_video(out)
            print(f"render + encode (default backend), {panels} panel(s): {args.frames / elapsed:6.1f} frames/s overall "
                  f"({info['frames']} frames, {info['video_codec']}/{info['audio_codec']}, {out.stat().st_size / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
