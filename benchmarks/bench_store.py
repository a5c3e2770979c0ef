"""Benchmark: the fdtools store against the reference layout (one .npy per sequence).

Measured side by side in one run on the same frames:
  * write MB/s (store writer, chunked + Blosc-LZ4, vs np.save per sequence),
  * sequential read MB/s (every sequence in order),
  * random 2-second windows (64 windows): the store reads only the chunks it needs; the reference
    loader np.load()s the whole file and slices (what FaceFormer/FaceDiffuser loaders do). The same
    with np.load(mmap_mode="r") is printed too, for completeness.

The reference layout is the one the literature ships: FaceFormer/CodeTalker/FaceDiffuser
``vertices_npy/<seq>.npy`` in float64 (formats.md §1.6), read and cast to float32 by the loaders. A
float32 .npy per sequence is measured as well, so the comparison is visible both ways. Write timings
include os.sync() so both layouts are measured to disk, not to the page cache.

Run:  .venv/bin/python benchmarks/bench_store.py [--sequences 40] [--vertices 23370] [--fps 25]
Targets (issue 2): random-window reads >= 3x faster than per-file .npy; writing <= 1.5x slower than .npy.
Page cache is warm for both layouts (the same for both; no cache dropping is possible here).
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from fdtools.formats.base import DatasetDescription, SourceSequence
from fdtools.store import DatasetWriter, open_store


def smooth_sequences(n_seq: int, n_vertices: int, fps: float, seconds: float, seed: int = 0):
    """Mesh-like frames: template + a few smooth deformation modes + sensor noise (compressible like real data)."""
    rng = np.random.default_rng(seed)
    template = rng.normal(size=(n_vertices * 3,)).astype(np.float32)
    modes = rng.normal(size=(6, n_vertices * 3)).astype(np.float32) * 0.01
    for i in range(n_seq):
        n_frames = int(seconds * fps * rng.uniform(0.7, 1.3))
        t = np.arange(n_frames)[:, None] / fps
        weights = np.sin(2 * np.pi * t * rng.uniform(0.3, 3.0, size=(1, 6)) + rng.uniform(0, 6, size=(1, 6))).astype(np.float32)
        frames = template + weights @ modes + rng.normal(scale=1e-4, size=(n_frames, n_vertices * 3)).astype(np.float32)
        yield f"S{i % 6}_e{i:02d}", frames.astype(np.float32)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sequences", type=int, default=40)
    ap.add_argument("--vertices", type=int, default=23370)
    ap.add_argument("--fps", type=float, default=25.0)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--windows", type=int, default=64)
    ap.add_argument("--workdir", type=Path, default=None)
    args = ap.parse_args()
    work = Path(args.workdir or tempfile.mkdtemp(prefix="fdtools-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    npy_dir, store_path = work / "vertices_npy", work / "store.zarr"
    shutil.rmtree(npy_dir, ignore_errors=True)
    shutil.rmtree(store_path, ignore_errors=True)
    npy_dir.mkdir()
    desc = DatasetDescription(kind="vertex", fps=args.fps, units="unknown", source_format="bench", n_vertices=args.vertices, topology_id="bench",
                              templates={f"S{s}": np.zeros((args.vertices, 3), np.float32) for s in range(6)})

    npy32_dir = work / "vertices_npy_f32"
    shutil.rmtree(npy32_dir, ignore_errors=True)
    npy32_dir.mkdir()

    def timed_npy_write(folder: Path, dtype: str) -> tuple[float, int]:
        os.sync()
        elapsed, nbytes = 0.0, 0
        for name, frames in smooth_sequences(args.sequences, args.vertices, args.fps, args.seconds):
            t0 = time.perf_counter()
            np.save(folder / f"{name}.npy", frames.astype(dtype))  # astype inside the timing: the f64 layout pays for its conversion
            elapsed += time.perf_counter() - t0
            nbytes += frames.nbytes
        t0 = time.perf_counter()
        os.sync()
        return elapsed + time.perf_counter() - t0, nbytes

    t_npy, total_bytes = timed_npy_write(npy_dir, "float64")
    t_npy32, _ = timed_npy_write(npy32_dir, "float32")
    # write: store (generation time excluded for both)
    os.sync()
    t_store = 0.0
    t0 = time.perf_counter()
    writer = DatasetWriter(store_path, "bench", desc, provenance={"command": "bench"}, resume_key="bench")
    t_store += time.perf_counter() - t0
    for name, frames in smooth_sequences(args.sequences, args.vertices, args.fps, args.seconds):
        seq = SourceSequence(name=name, subject=name.split("_")[0], frames=frames, fps=args.fps, source_file=name, source_sha256="0")
        t0 = time.perf_counter()
        writer.add(seq)
        t_store += time.perf_counter() - t0
    t0 = time.perf_counter()
    writer.commit()
    os.sync()
    t_store += time.perf_counter() - t0
    mb = total_bytes / 1e6

    # sequential read
    ds = open_store(store_path)["bench"]
    names = ds.sequences
    t0 = time.perf_counter()
    for name in names:
        np.load(npy_dir / f"{name}.npy").astype(np.float32)
    t_read_npy = time.perf_counter() - t0
    t0 = time.perf_counter()
    for name in names:
        np.load(npy32_dir / f"{name}.npy")
    t_read_npy32 = time.perf_counter() - t0
    t0 = time.perf_counter()
    for name in names:
        ds.sequence(name).frames
    t_read_store = time.perf_counter() - t0

    # random 2-second windows
    rng = np.random.default_rng(1)
    win = int(2 * args.fps)
    picks = []
    for _ in range(args.windows):
        name = names[int(rng.integers(len(names)))]
        n = ds.sequence(name).n_frames
        start = int(rng.integers(0, max(1, n - win)))
        picks.append((name, start))
    t0 = time.perf_counter()
    for name, start in picks:
        np.load(npy_dir / f"{name}.npy").astype(np.float32)[start:start + win]
    t_win_npy = time.perf_counter() - t0
    t0 = time.perf_counter()
    for name, start in picks:
        np.load(npy32_dir / f"{name}.npy")[start:start + win]
    t_win_npy32 = time.perf_counter() - t0
    t0 = time.perf_counter()
    for name, start in picks:  # np.array(...) copies, so the pages are really read
        np.array(np.load(npy32_dir / f"{name}.npy", mmap_mode="r")[start:start + win])
    t_win_mmap = time.perf_counter() - t0
    t0 = time.perf_counter()
    for name, start in picks:
        ds.sequence(name).read_frames(start, start + win)
    t_win_store = time.perf_counter() - t0

    def size(p: Path) -> float:
        return sum(f.stat().st_size for f in p.rglob("*") if f.is_file()) / 1e6

    print(f"data: {args.sequences} sequences, {args.vertices} vertices, {mb:.0f} MB of float32 frames; workdir {work}")
    print(f"on disk: reference npy (float64) {size(npy_dir):.0f} MB, npy float32 {size(npy32_dir):.0f} MB, store {size(store_path):.0f} MB")
    print(f"write (to disk)  reference {mb / t_npy:7.1f} MB/s  npy-f32 {mb / t_npy32:7.1f} MB/s  store {mb / t_store:7.1f} MB/s")
    print(f"   store time / reference time {t_store / t_npy:5.2f}x (target <= 1.5x); / npy-f32 time {t_store / t_npy32:5.2f}x")
    print(f"sequential read  reference {mb / t_read_npy:7.1f} MB/s  npy-f32 {mb / t_read_npy32:7.1f} MB/s  store {mb / t_read_store:7.1f} MB/s")
    print(f"{args.windows} random 2 s windows  reference {t_win_npy * 1e3:7.1f} ms  npy-f32 {t_win_npy32 * 1e3:7.1f} ms  npy-f32 mmap {t_win_mmap * 1e3:7.1f} ms  store {t_win_store * 1e3:7.1f} ms")
    print(f"   store speed-up: {t_win_npy / t_win_store:5.2f}x vs reference (target >= 3x), {t_win_npy32 / t_win_store:5.2f}x vs npy-f32, {t_win_mmap / t_win_store:5.2f}x vs mmap")
    if args.workdir is None:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
