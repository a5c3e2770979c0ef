"""Benchmark: preview rendering speed at BIWI size (23370 vertices) on this machine's CPU.

Measured side by side in one run, on the same animated mesh, one ``--size`` x ``--size`` panel. The mesh is the real
BIWI topology (``../shared/data/topology/BIWI.ply``) when the shared data is there, else a procedural
face of the same size; it moves through the synthetic face model's smooth control fields (jaw, lips,
brows) driven by sinusoids, so its triangles stay as small as a real face's (per-vertex noise would
stretch every triangle over many pixels and measure a mesh no dataset has):
  * render only, per backend: the numba rasteriser ("cpu", 1x and 2x2 supersampling) and OpenGL through
    moderngl on EGL ("gl", Mesa llvmpipe, 4x MSAA), smooth shading (normals on the CPU) and flat;
  * render + H.264 encode through Mp4Writer (libx264 veryfast, crf 20, audio muxed) with the default
    backend, one panel and two side-by-side panels (ground truth vs a prediction).

Timing (the shared harness, benchmarks/_timing.py): every side is built and warmed up first (numba
JIT, shader compilation); then the sides run interleaved in ABBA order over ``--rounds`` rounds, one
timed block of ``--frames`` frames per side and round. Per side, the medians of its clean blocks:
  * frames/s: frames over the block's wall time, with ``--threads`` threads (numba's and BLAS's in
    this process, llvmpipe's through LP_NUM_THREADS for gl; libx264 in ffmpeg keeps its own). The
    cpu backend's kernels run on numba's threads (row bands, parallel loops);
  * CPU ms per frame: CPU seconds of this process over all its threads (encode blocks add the ffmpeg
    process, waited for at the end of the block). With ``--threads 1`` it hardly moves under load:
    the figure to compare across runs on a shared machine;
  * others: the share of the machine other processes used during the block; blocks where it exceeds
    ``--max-others`` are flagged and left out of the medians (the table says how many).
The header prints the load average and every side's settings (backend, supersampling or MSAA,
shading, size, vertices, faces).

Run:  .venv/bin/python benchmarks/bench_render.py [--vertices 23370] [--frames 60] [--size 512] [--rounds 2] [--threads N]
"""

from __future__ import annotations

import argparse
import os
import tempfile
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from _timing import NOTE_HEADER, abba, format_table, load_line, summarize, timed_block
from fdtools.errors import MissingDependencyError
from fdtools.render.mesh import CPUMeshRenderer, GLMeshRenderer, mesh_renderer
from fdtools.render.video import Mp4Writer, probe_video
from fdtools.synth.face_model import face_model_for


def animated(model, n_frames: int) -> np.ndarray:
    """(T, V, 3) frames: every control field of ``model`` driven by its own slow sinusoid."""
    t = np.arange(n_frames) / 25.0
    controls = {name: 0.5 + 0.5 * np.sin(2 * np.pi * (0.6 + 0.37 * i) * t + i) for i, name in enumerate(model.fields)}
    return model.animate(model.vertices, controls)


def set_threads(threads: int) -> None:
    """Thread counts of everything that renders in this process; llvmpipe reads its own when the first GL context opens."""
    import numba
    from threadpoolctl import threadpool_limits

    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    threadpool_limits(threads)
    os.environ["LP_NUM_THREADS"] = str(threads)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--vertices", type=int, default=23370)
    parser.add_argument("--frames", type=int, default=60, help="frames per timed block")
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--rounds", type=int, default=2, help="ABBA rounds: one block per side and round")
    parser.add_argument("--threads", type=int, default=os.cpu_count(), help="numba, BLAS and llvmpipe threads (default: one per CPU)")
    parser.add_argument("--max-others", type=float, default=0.25, help="flag blocks where other processes used more of the machine")
    args = parser.parse_args()
    set_threads(args.threads)
    model, source = face_model_for("biwi", args.vertices, 23370)
    template, faces = model.vertices.astype(np.float32), model.faces
    frames = animated(model, args.frames)
    size = {"width": args.size, "height": args.size}
    audio = np.zeros(int(args.frames / 25 * 16000), np.float32)
    makers = {"cpu 1x": lambda s: CPUMeshRenderer(faces, template, supersample=1, shading=s, **size),
              "cpu 2x2": lambda s: CPUMeshRenderer(faces, template, supersample=2, shading=s, **size),
              "gl msaa4": lambda s: GLMeshRenderer(faces, template, shading=s, **size)}

    with ExitStack() as stack, tempfile.TemporaryDirectory() as tmp:
        steps, settings, skipped = {}, {}, []
        for shading in ("smooth", "flat"):
            for name, make in makers.items():
                try:
                    renderer = stack.enter_context(make(shading))
                except MissingDependencyError as err:  # no EGL on this machine: report, measure the rest
                    skipped.append(f"{name} {shading}: {err}")
                    continue
                side = f"render {name} {shading}"
                steps[side] = lambda rd=renderer: [rd.render(f) for f in frames]
                aa = f"supersample {renderer.supersample}x{renderer.supersample}" if name.startswith("cpu") else \
                    f"MSAA {min(4, renderer.ctx.max_samples)}"
                settings[side] = [name.split()[0], aa, shading, f"{args.size}x{args.size}"]
        default = stack.enter_context(mesh_renderer(faces, template, **size))
        for panels in (1, 2):
            side = f"encode {panels} panel{'s' if panels > 1 else ''}"
            out = Path(tmp) / f"bench{panels}.mp4"

            def encode(panels=panels, out=out) -> None:
                with Mp4Writer(out, (args.size * panels, args.size), 25.0, audio=audio) as writer:
                    for f in frames:
                        writer.write(np.concatenate([default.render(f) for _ in range(panels)], axis=1))

            steps[side] = encode
            backend = "gl" if isinstance(default, GLMeshRenderer) else "cpu"
            settings[side] = [f"{backend} (default) + libx264", f"supersample {default.supersample}x{default.supersample}", default.shading,
                              f"{args.size * panels}x{args.size}"]
        for step in steps.values():  # warm-up, not timed: JIT, shaders, the first ffmpeg start
            step()

        print(f"mesh: {source}, {len(template)} vertices, {len(faces)} faces; {args.frames} frames per block; {len(steps)} sides ABBA over "
              f"{args.rounds} round(s); {args.threads} thread(s); {load_line(args.max_others)}")
        for note in skipped:
            print(f"  skipped {note}")
        blocks = []
        for side in abba(list(steps), args.rounds):
            # encode blocks wait for their ffmpeg process: its CPU counts (children=True)
            with timed_block(side, blocks, limit=args.max_others, children=side.startswith("encode"), frames=args.frames):
                steps[side]()
        rows = []
        for side in steps:
            s = summarize(side, blocks, per="frames")
            rows.append([side, *settings[side], str(len(template)), str(len(faces)), f"{1 / s.wall_s:.1f}", f"{1000 * s.cpu_s:.0f}", *s.cells()])
        print(format_table(["side", "backend", "antialiasing", "shading", "size", "vertices", "faces", "frames/s (wall)", "CPU ms/frame",
                            *NOTE_HEADER], rows, align="lllllrrrrrr"))
        for panels in (1, 2):
            out = Path(tmp) / f"bench{panels}.mp4"
            info = probe_video(out)
            print(f"  encode, {panels} panel(s): {info['frames']} frames, {info['video_codec']}/{info['audio_codec']}, "
                  f"{out.stat().st_size / 1e3:.0f} kB")


if __name__ == "__main__":
    main()
