"""Benchmark: the fdtools store against one .npy file per sequence, on the same frames, in one run.

Sides (named the same way in the output):

* **store**: the fdtools zarr store: one flat float32 frames array, uncompressed, chunked along time
  (about 4 MiB per chunk); a window reads only the chunk files that hold it;
* **npy-f32 mmap** (the headline baseline for random windows): a float32 ``.npy`` per sequence opened
  with ``np.load(mmap_mode="r")`` and the window copied out, so only its pages are read;
* **npy-f32 load**: the same files, ``np.load`` of the whole file, then sliced;
* **reference**: the layout the literature ships, FaceFormer/CodeTalker/FaceDiffuser
  ``vertices_npy/<seq>.npy`` in float64 (formats.md §1.6), loaded whole and cast to float32 as their
  loaders do (the reference's own cost, not the strongest baseline).

Measured: write MB/s (to disk: ``os.sync()`` inside the timing for every side), sequential read of
every sequence, and ``--windows`` random 2-second windows (the same windows for every side).
Page cache: every timed read pass runs twice, once *warm* (each side's files read once right before
its pass) and once *cold* (each side's files evicted with ``posix_fadvise(DONTNEED)`` right before its
pass; this drops only this benchmark's files, needs no root, and is done identically for every
side). Passes are repeated ``--repeats`` times with the sides interleaved; medians are printed.

Run:  .venv/bin/python benchmarks/bench_store.py [--sequences 40] [--vertices 23370] [--fps 25] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from fdtools.formats.base import DatasetDescription, SourceSequence
from fdtools.store import DatasetWriter, open_store


def smooth_sequences(n_seq: int, n_vertices: int, fps: float, seconds: float, seed: int = 0):
    """Mesh-like frames: template + a few smooth deformation modes + sensor noise."""
    rng = np.random.default_rng(seed)
    template = rng.normal(size=(n_vertices * 3,)).astype(np.float32)
    modes = rng.normal(size=(6, n_vertices * 3)).astype(np.float32) * 0.01
    for i in range(n_seq):
        n_frames = int(seconds * fps * rng.uniform(0.7, 1.3))
        t = np.arange(n_frames)[:, None] / fps
        weights = np.sin(2 * np.pi * t * rng.uniform(0.3, 3.0, size=(1, 6)) + rng.uniform(0, 6, size=(1, 6))).astype(np.float32)
        frames = template + weights @ modes + rng.normal(scale=1e-4, size=(n_frames, n_vertices * 3)).astype(np.float32)
        yield f"S{i % 6}_e{i:02d}", frames.astype(np.float32)


def files_of(path: Path) -> list[Path]:
    return [f for f in path.rglob("*") if f.is_file()]


def warm(path: Path) -> None:
    for f in files_of(path):
        with open(f, "rb") as fh:
            while fh.read(1 << 24):
                pass


def evict(path: Path) -> None:
    os.sync()  # only clean pages can be dropped
    for f in files_of(path):
        fd = os.open(f, os.O_RDONLY)
        try:
            os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
        finally:
            os.close(fd)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sequences", type=int, default=40)
    ap.add_argument("--vertices", type=int, default=23370)
    ap.add_argument("--fps", type=float, default=25.0)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--windows", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workdir", type=Path, default=None)
    args = ap.parse_args()
    work = Path(args.workdir or tempfile.mkdtemp(prefix="fdtools-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    dirs = {"reference": work / "vertices_npy", "npy-f32": work / "vertices_npy_f32"}
    store_path = work / "store.zarr"
    for p in (*dirs.values(), store_path):
        shutil.rmtree(p, ignore_errors=True)
    for p in dirs.values():
        p.mkdir()
    desc = DatasetDescription(kind="vertex", fps=args.fps, units="unknown", source_format="bench", n_vertices=args.vertices, topology_id="bench",
                              templates={f"S{s}": np.zeros((args.vertices, 3), np.float32) for s in range(6)})

    # -- write (frame generation excluded; os.sync inside every side's timing) -------------------
    def timed_npy_write(folder: Path, dtype: str) -> tuple[float, int]:
        os.sync()
        elapsed, nbytes = 0.0, 0
        for name, frames in smooth_sequences(args.sequences, args.vertices, args.fps, args.seconds):
            t0 = time.perf_counter()
            np.save(folder / f"{name}.npy", frames.astype(dtype))  # the float64 layout pays for its conversion
            elapsed += time.perf_counter() - t0
            nbytes += frames.nbytes
        t0 = time.perf_counter()
        os.sync()
        return elapsed + time.perf_counter() - t0, nbytes

    t_write = {}
    t_write["reference"], total_bytes = timed_npy_write(dirs["reference"], "float64")
    t_write["npy-f32"], _ = timed_npy_write(dirs["npy-f32"], "float32")
    os.sync()
    t0 = time.perf_counter()
    writer = DatasetWriter(store_path, "bench", desc, provenance={"command": "bench"}, resume_key="bench")
    t_store = time.perf_counter() - t0
    for name, frames in smooth_sequences(args.sequences, args.vertices, args.fps, args.seconds):
        seq = SourceSequence(name=name, subject=name.split("_")[0], frames=frames, fps=args.fps, source_file=name, source_sha256="0")
        t0 = time.perf_counter()
        writer.add(seq)
        t_store += time.perf_counter() - t0
    t0 = time.perf_counter()
    writer.commit()
    os.sync()
    t_write["store"] = t_store + time.perf_counter() - t0
    mb = total_bytes / 1e6

    ds = open_store(store_path)["bench"]
    names = ds.sequences
    rng = np.random.default_rng(1)
    win = int(2 * args.fps)
    picks = []
    for _ in range(args.windows):
        name = names[int(rng.integers(len(names)))]
        start = int(rng.integers(0, max(1, ds.sequence(name).n_frames - win)))
        picks.append((name, start))
    ref, f32 = dirs["reference"], dirs["npy-f32"]
    # side -> (files it reads, sequential reader, window reader)
    sides: dict[str, tuple[Path, Callable[[str], object], Callable[[str, int], object]]] = {
        "store": (store_path, lambda n: ds.sequence(n).frames, lambda n, s: ds.sequence(n).read_frames(s, s + win)),
        "npy-f32 mmap": (f32, lambda n: np.array(np.load(f32 / f"{n}.npy", mmap_mode="r")),
                         lambda n, s: np.array(np.load(f32 / f"{n}.npy", mmap_mode="r")[s:s + win])),  # the copy really reads the pages
        "npy-f32 load": (f32, lambda n: np.load(f32 / f"{n}.npy"), lambda n, s: np.load(f32 / f"{n}.npy")[s:s + win]),
        "reference": (ref, lambda n: np.load(ref / f"{n}.npy").astype(np.float32), lambda n, s: np.load(ref / f"{n}.npy").astype(np.float32)[s:s + win]),
    }
    timings: dict[tuple[str, str, str], list[float]] = {}
    for _ in range(args.repeats):
        for cache in ("warm", "cold"):
            for side, (path, sequential, window) in sides.items():
                for what in ("sequential", "windows"):
                    (warm if cache == "warm" else evict)(path)
                    t0 = time.perf_counter()
                    if what == "sequential":
                        for name in names:
                            sequential(name)
                    else:
                        for name, start in picks:
                            window(name, start)
                    timings.setdefault((cache, side, what), []).append(time.perf_counter() - t0)
    med = {k: statistics.median(v) for k, v in timings.items()}

    def size(p: Path) -> float:
        return sum(f.stat().st_size for f in files_of(p)) / 1e6

    print(f"data: {args.sequences} sequences, {args.vertices} vertices, {mb:.0f} MB of float32 frames; workdir {work}")
    print(f"on disk: reference npy (float64) {size(ref):.0f} MB, npy float32 {size(f32):.0f} MB, store (uncompressed) {size(store_path):.0f} MB")
    print(f"write (to disk)  reference {mb / t_write['reference']:7.1f} MB/s  npy-f32 {mb / t_write['npy-f32']:7.1f} MB/s  "
          f"store {mb / t_write['store']:7.1f} MB/s")
    print(f"   store write time / npy-f32 {t_write['store'] / t_write['npy-f32']:5.2f}x, / reference {t_write['store'] / t_write['reference']:5.2f}x")
    print(f"medians of {args.repeats} interleaved passes; warm = each side's files read right before its pass, "
          f"cold = each side's files evicted (posix_fadvise DONTNEED) right before its pass")
    for cache in ("warm", "cold"):
        seq_line = "  ".join(f"{side} {mb / med[(cache, side, 'sequential')]:7.1f} MB/s" for side in sides)
        win_line = "  ".join(f"{side} {med[(cache, side, 'windows')] * 1e3:7.1f} ms" for side in sides)
        print(f"[{cache}] sequential read  {seq_line}")
        print(f"[{cache}] {args.windows} random 2 s windows  {win_line}")
        store_t = med[(cache, "store", "windows")]
        print(f"[{cache}]    store speed-up on windows: {med[(cache, 'npy-f32 mmap', 'windows')] / store_t:5.2f}x vs npy-f32 mmap (headline), "
              f"{med[(cache, 'npy-f32 load', 'windows')] / store_t:5.2f}x vs npy-f32 load, {med[(cache, 'reference', 'windows')] / store_t:5.2f}x vs reference (float64 load + convert)")
    if args.workdir is None:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
