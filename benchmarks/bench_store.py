"""Benchmark: the fdtools store against one .npy file per sequence, on the same frames, in one run.

Sides (named the same way in the output):

* **store**: the fdtools zarr store: one flat float32 frames array, uncompressed, chunked along time
  (about 32 MiB per chunk, ``--chunk-mib`` adds stores with other sizes); a window reads only the rows it needs
  from the chunk files that hold it;
* **npy-f32 mmap** (the headline baseline for random windows): a float32 ``.npy`` per sequence opened
  with ``np.load(mmap_mode="r")`` and the window copied out, so only its pages are read;
* **npy-f32 load**: the same files, ``np.load`` of the whole file, then sliced;
* **reference**: the layout the literature ships, FaceFormer/CodeTalker/FaceDiffuser
  ``vertices_npy/<seq>.npy`` in float64 (formats.md §1.6), loaded whole and cast to float32 as their
  loaders do (the reference's own cost, not the strongest baseline).

Measured: write MB/s (to disk: ``os.sync()`` inside the timing for every side; the frames are generated
once, in memory, before any timing), sequential read of every sequence, and ``--windows`` random
2-second windows (the same windows for every side). Page cache: every timed read pass runs three
times, *warm* (each side's files evicted, then read whole right before its pass), *re-read* (each side's files
evicted, then the same pass run once untimed right before: the pages are in the cache the way that
side's own reads bring them in, as in a training run's later epochs; how pages entered the cache sets
how fast they copy out, by up to 2x on the machines measured) and *cold* (each side's files evicted with
``posix_fadvise(DONTNEED)`` right before its pass; this drops only this benchmark's files, needs no
root, and is done identically for every side).

Timing (the shared harness, benchmarks/_timing.py): every pass is one timed block. The write passes
repeat ``--repeats`` times, then the read passes (warm, re-read, then cold, per repeat); in both the sides run
in ABBA order across repeats, so a drift of the machine's load hits every side alike. Per pass and
side the table gives the medians of the clean blocks: wall seconds (with the throughput from them),
CPU seconds of this process (user + system: the kernel's page copies count, waiting for the disk does
not, so a cold pass's wall minus CPU is mostly I/O wait) and *others*, the share of the machine other
processes used during the block (the kernel's writeback threads count there too); blocks where others
exceed ``--max-others`` are flagged and left out. Below it, the store against npy-f32 mmap as a speed
ratio (npy-f32 mmap's time over the store's; above 1 the store is faster).

Run:  .venv/bin/python benchmarks/bench_store.py [--sequences 40] [--vertices 23370] [--fps 25] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from _timing import NOTE_HEADER, Block, Summary, abba_rounds, format_table, load_line, summarize, timed_block
from fdtools.formats.base import DatasetDescription, SourceSequence
from fdtools.store import DatasetWriter, layout, open_store


# warm: evicted, then the files read whole before the pass (pages as a sequential read leaves them); re-read: evicted,
# then the pass itself once (pages as the reads bring them in, like a training run's later epochs); cold
CACHE_STATES = ("warm", "re-read", "cold")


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
    """Evict, then read every file whole: the same page-cache state for every side, whatever came before
    (pages a write left copy out faster than pages read back, so without the eviction the first repeat
    would measure the writes' pages)."""
    evict(path)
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
    ap.add_argument("--chunk-mib", type=str, default=None,
                    help="also write and read stores with these frames-chunk sizes, comma-separated MiB (e.g. 16,64); "
                         f"the side 'store' keeps the format's {layout.FRAME_CHUNK_BYTES >> 20} MiB")
    ap.add_argument("--max-others", type=float, default=0.25, help="flag blocks where other processes used more of the machine")
    ap.add_argument("--workdir", type=Path, default=None)
    args = ap.parse_args()
    extra_chunk_mib = [float(v) for v in args.chunk_mib.split(",")] if args.chunk_mib else []
    if any(not (0 < v <= 1024) for v in extra_chunk_mib):
        ap.error("--chunk-mib: every size must be in (0, 1024] MiB")
    work = Path(args.workdir or tempfile.mkdtemp(prefix="fdtools-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    ref, f32 = work / "vertices_npy", work / "vertices_npy_f32"
    store_path = work / "store.zarr"
    # side name -> (store path, frames-chunk bytes)
    stores = {"store": (store_path, layout.FRAME_CHUNK_BYTES)}
    for mib in extra_chunk_mib:
        stores[f"store {mib:g} MiB"] = (work / f"store-{mib:g}MiB.zarr", int(mib * (1 << 20)))
    desc = DatasetDescription(kind="vertex", fps=args.fps, units="unknown", source_format="bench", n_vertices=args.vertices, topology_id="bench",
                              templates={f"S{s}": np.zeros((args.vertices, 3), np.float32) for s in range(6)})
    sequences = list(smooth_sequences(args.sequences, args.vertices, args.fps, args.seconds))
    mb = sum(frames.nbytes for _, frames in sequences) / 1e6
    blocks: list[Block] = []

    # -- write: each side rewrites all its files per block, os.sync inside the block --------------
    def write_npy(folder: Path, dtype: str) -> None:
        for name, frames in sequences:
            np.save(folder / f"{name}.npy", frames.astype(dtype))  # the float64 layout pays for its conversion

    def write_store(path: Path, chunk_bytes: int) -> None:
        default_bytes, layout.FRAME_CHUNK_BYTES = layout.FRAME_CHUNK_BYTES, chunk_bytes  # the writer sizes chunks from it
        try:
            writer = DatasetWriter(path, "bench", desc, provenance={"command": "bench"}, resume_key="bench")
            for name, frames in sequences:
                writer.add(SourceSequence(name=name, subject=name.split("_")[0], frames=frames, fps=args.fps, source_file=name, source_sha256="0"))
            writer.commit()
        finally:
            layout.FRAME_CHUNK_BYTES = default_bytes

    writers: dict[str, tuple[Path, Callable[[], None]]] = {"reference": (ref, lambda: write_npy(ref, "float64")),
                                                           "npy-f32": (f32, lambda: write_npy(f32, "float32"))}
    for side, (path, chunk_bytes) in stores.items():
        writers[side] = (path, lambda path=path, chunk_bytes=chunk_bytes: write_store(path, chunk_bytes))
    for order in abba_rounds(list(writers), args.repeats):
        for side in order:
            path, write = writers[side]
            shutil.rmtree(path, ignore_errors=True)
            if side not in stores:
                path.mkdir(parents=True)
            os.sync()  # earlier dirty pages are not this side's to flush
            with timed_block(f"write {side}", blocks, limit=args.max_others):
                write()
                os.sync()

    datasets = {side: open_store(path)["bench"] for side, (path, _) in stores.items()}
    ds = datasets["store"]
    names = ds.sequences
    rng = np.random.default_rng(1)
    win = int(2 * args.fps)
    picks = []
    for _ in range(args.windows):
        name = names[int(rng.integers(len(names)))]
        start = int(rng.integers(0, max(1, ds.sequence(name).n_frames - win)))
        picks.append((name, start))
    # side -> (files it reads, sequential reader, window reader)
    sides: dict[str, tuple[Path, Callable[[str], object], Callable[[str, int], object]]] = {
        side: (stores[side][0], lambda n, d=d: d.sequence(n).frames, lambda n, s, d=d: d.sequence(n).read_frames(s, s + win))
        for side, d in datasets.items()}
    sides.update({
        "npy-f32 mmap": (f32, lambda n: np.array(np.load(f32 / f"{n}.npy", mmap_mode="r")),
                         lambda n, s: np.array(np.load(f32 / f"{n}.npy", mmap_mode="r")[s:s + win])),  # the copy really reads the pages
        "npy-f32 load": (f32, lambda n: np.load(f32 / f"{n}.npy"), lambda n, s: np.load(f32 / f"{n}.npy")[s:s + win]),
        "reference": (ref, lambda n: np.load(ref / f"{n}.npy").astype(np.float32), lambda n, s: np.load(ref / f"{n}.npy").astype(np.float32)[s:s + win]),
    })
    def read_pass(what: str, sequential: Callable[[str], object], window: Callable[[str, int], object]) -> None:
        if what == "sequential":
            for name in names:
                sequential(name)
        else:
            for name, start in picks:
                window(name, start)

    for order in abba_rounds(list(sides), args.repeats):
        for cache in CACHE_STATES:
            for side in order:
                path, sequential, window = sides[side]
                for what in ("sequential", "windows"):
                    (evict if cache != "warm" else warm)(path)
                    if cache == "re-read":  # the pages come in the way this very pass brings them
                        read_pass(what, sequential, window)
                    with timed_block(f"{cache} {what} {side}", blocks, limit=args.max_others):
                        read_pass(what, sequential, window)

    def size(p: Path) -> float:
        return sum(f.stat().st_size for f in files_of(p)) / 1e6

    print(f"data: {args.sequences} sequences, {args.vertices} vertices, {mb:.0f} MB of float32 frames (held in memory for the writes); "
          f"workdir {work}")
    print(f"on disk: reference npy (float64) {size(ref):.0f} MB, npy float32 {size(f32):.0f} MB, store (uncompressed) {size(store_path):.0f} MB")
    for side, d in datasets.items():
        print(f"{side}: frames chunks of {d._frames.chunks[0]} frames ({stores[side][1] / (1 << 20):g} MiB target)")
    print(f"{args.repeats} repeat(s), sides in ABBA order; warm = each side's files evicted and read whole right before its pass, re-read = evicted, "
          f"then the same pass run once untimed right before, cold = each side's files evicted (posix_fadvise DONTNEED) right before "
          f"its pass; {load_line(args.max_others)}")
    passes = [("write (to disk)", "write", list(writers))] + [(f"{cache} {label}", f"{cache} {what}", list(sides))
                                                              for cache in CACHE_STATES
                                                              for what, label in (("sequential", "sequential read"),
                                                                                  ("windows", f"{args.windows} random 2 s windows"))]
    summary: dict[str, Summary] = {}
    rows = []
    for title, prefix, pass_sides in passes:
        for side in pass_sides:
            s = summary[f"{prefix} {side}"] = summarize(f"{prefix} {side}", blocks)
            speed = "" if prefix.endswith("windows") else f"{mb / s.wall_s:.1f}"  # windows read a fraction of the data: time only
            rows.append([title, side, f"{s.wall_s:.3f}", f"{s.cpu_s:.3f}", speed, *s.cells()])
    print(format_table(["pass", "side", "wall s", "CPU s", "MB/s", *NOTE_HEADER], rows, align="llrrrrr"))
    w = {side: summary[f"write {side}"].wall_s for side in writers}
    for side in stores:
        print(f"{side} write time / npy-f32 {w[side] / w['npy-f32']:.2f}x, / reference {w[side] / w['reference']:.2f}x")
    for cache in CACHE_STATES:
        for what in ("sequential", "windows"):
            t = {side: summary[f"{cache} {what} {side}"].wall_s for side in sides}
            for side in stores:
                print(f"[{cache}] {what}: {side} speed {t['npy-f32 mmap'] / t[side]:.2f}x npy-f32 mmap"
                      f"{' (headline)' if what == 'windows' and side == 'store' else ''}, {t['npy-f32 load'] / t[side]:.2f}x npy-f32 load, "
                      f"{t['reference'] / t[side]:.2f}x reference (float64 load + convert)")
    if args.workdir is None:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
