"""Benchmark: preview rendering speed at BIWI size (23370 vertices), on this machine's CPU (Mesa llvmpipe via EGL).

Measured in one run on the same animated mesh (procedural face, template + smooth deformation modes):
  * render only: MeshRenderer.render() per frame, smooth shading (normals on the CPU) and flat shading
    (normals from screen-space derivatives), one 512x512 panel, 4x MSAA;
  * render + H.264 encode: the same frames through Mp4Writer (libx264 veryfast, crf 20) with audio muxed,
    one panel and two side-by-side panels (ground truth vs a prediction).

Run:  .venv/bin/python benchmarks/bench_render.py [--vertices 23370] [--frames 100] [--size 512]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from fdtools.render.mesh import MeshRenderer
from fdtools.render.video import Mp4Writer, probe_video
from fdtools.synth.face_model import procedural_face


def animated(template: np.ndarray, n_frames: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    modes = rng.normal(size=(4, *template.shape)).astype(np.float32) * 0.002
    t = np.arange(n_frames)[:, None, None, None] / 25.0
    weights = np.sin(2 * np.pi * np.array([1.3, 2.1, 3.7, 0.6])[None, :, None, None] * t)
    return template[None] + (weights * modes[None]).sum(axis=1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--vertices", type=int, default=23370)
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--size", type=int, default=512)
    args = parser.parse_args()
    template, faces = procedural_face(args.vertices)
    template = template.astype(np.float32)
    frames = animated(template, args.frames)
    print(f"mesh: {len(template)} vertices, {len(faces)} faces; {args.frames} frames; panel {args.size}x{args.size}; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    for shading in ("smooth", "flat"):
        with MeshRenderer(faces, template, width=args.size, height=args.size, shading=shading) as renderer:
            renderer.render(frames[0])  # warm-up: shader compilation
            began, cpu = time.perf_counter(), time.process_time()
            for f in frames:
                renderer.render(f)
            elapsed, cpu = time.perf_counter() - began, time.process_time() - cpu
        print(f"render only, {shading:6s}: {args.frames / elapsed:7.1f} frames/s  ({1000 * cpu / args.frames:.0f} ms CPU per frame, all threads)")
    audio = np.zeros(int(args.frames / 25 * 16000), np.float32)
    with tempfile.TemporaryDirectory() as tmp:
        for panels in (1, 2):
            out = Path(tmp) / f"bench{panels}.mp4"
            with MeshRenderer(faces, template, width=args.size, height=args.size) as renderer:
                renderer.render(frames[0])
                began = time.perf_counter()
                with Mp4Writer(out, (args.size * panels, args.size), 25.0, audio=audio) as writer:
                    for f in frames:
                        writer.write(np.concatenate([renderer.render(f) for _ in range(panels)], axis=1))
                elapsed = time.perf_counter() - began
            info = probe_video(out)
            print(f"render + encode, {panels} panel(s): {args.frames / elapsed:7.1f} frames/s "
                  f"({info['frames']} frames, {info['video_codec']}/{info['audio_codec']}, {out.stat().st_size / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
