"""Benchmark: BIWI ingest at the full 23370-vertex size against just reading the same .vl files.

For each data scale (1x and 4x by default) it synthesizes a raw BIWI tree, then measures, side by side:
  * raw read: every .vl frame of the ingested (emotional) sequences read into numpy and stacked per
    sequence, in one process — the cost floor of touching the data;
  * ingest: `fdtools ingest biwi --workers N` in a subprocess, end to end (parse, resample audio,
    align, stats, store write, commit), with the peak RSS of its whole process tree (main + workers)
    sampled every 20 ms.
Both read from a warm page cache (the raw read runs first). Throughput is in MB of .vl source per s.

Run:  .venv/bin/python benchmarks/bench_ingest.py [--subjects 2] [--sentences 4] [--seconds 4] [--scales 1,4] [--workers 2]
Targets (issue 3): ingest >= 0.5x raw-read throughput with 2 workers; peak RSS < 1 GB, flat from 1x to 4x.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import psutil

from fdtools.synth import get_synth


def raw_read(src: Path) -> tuple[float, int, int]:
    """Read every emotional sequence's .vl frames into one array per sequence; (seconds, bytes, frames)."""
    nbytes = frames = 0
    t0 = time.perf_counter()
    for seq_dir in sorted(src.glob("faces/*/e*")):
        files = sorted(seq_dir.glob("frame_*.vl"), key=lambda p: int(p.stem.split("_")[1]))
        arrays = []
        for f in files:
            data = f.read_bytes()
            n = int(np.frombuffer(data, "<u4", count=1)[0])
            arrays.append(np.frombuffer(data, "<f4", offset=4, count=3 * n).reshape(n, 3))
            nbytes += len(data)
        np.stack(arrays)
        frames += len(files)
    return time.perf_counter() - t0, nbytes, frames


def write_floor(src: Path, out: Path) -> float:
    """Seconds to just write the same frames as raw float32 files and sync: what any converter pays."""
    out.mkdir(parents=True, exist_ok=True)
    os.sync()
    t0 = time.perf_counter()
    for seq_dir in sorted(src.glob("faces/*/e*")):
        files = sorted(seq_dir.glob("frame_*.vl"))
        frames = np.stack([np.frombuffer(f.read_bytes(), "<f4", offset=4) for f in files])
        frames.tofile(out / f"{seq_dir.parent.name}_{seq_dir.name}.f32")
    os.sync()
    return time.perf_counter() - t0


def ingest_with_peak_rss(src: Path, store: Path, workers: int) -> tuple[float, float]:
    """Run the CLI ingest in a subprocess; (seconds, peak RSS of the process tree in MB)."""
    fdtools = Path(sys.executable).with_name("fdtools")
    t0 = time.perf_counter()
    proc = subprocess.Popen([str(fdtools), "ingest", "biwi", str(src), "--out", str(store), "--workers", str(workers), "--json"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    peak = 0
    parent = psutil.Process(proc.pid)
    done = threading.Event()

    def sample() -> None:
        nonlocal peak
        while not done.is_set():
            try:
                tree = [parent] + parent.children(recursive=True)
                peak = max(peak, sum(p.memory_info().rss for p in tree if p.is_running()))
            except psutil.Error:
                pass
            time.sleep(0.02)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    _, err = proc.communicate()
    elapsed = time.perf_counter() - t0
    done.set()
    sampler.join()
    if proc.returncode:
        raise SystemExit(f"ingest failed: {err.decode()[-2000:]}")
    return elapsed, peak / 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=2)
    ap.add_argument("--sentences", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--scales", default="1,4")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--workdir", type=Path, default=None)
    args = ap.parse_args()
    work = Path(args.workdir or tempfile.mkdtemp(prefix="fdtools-bench-ingest-"))
    write, _ = get_synth("biwi")
    rows = []
    for scale in (int(s) for s in args.scales.split(",")):
        src, store = work / f"biwi_x{scale}", work / f"store_x{scale}.zarr"
        shutil.rmtree(src, ignore_errors=True)
        shutil.rmtree(store, ignore_errors=True)
        write(src, subjects=args.subjects, sentences=args.sentences * scale, seconds=args.seconds, vertices=None, seed=0)
        t_raw, nbytes, frames = raw_read(src)
        t_floor = write_floor(src, work / "floor")
        shutil.rmtree(work / "floor", ignore_errors=True)
        os.sync()
        t_ingest, peak_mb = ingest_with_peak_rss(src, store, args.workers)
        t0 = time.perf_counter()
        os.sync()  # the floor is measured to disk, so the ingest is too
        t_ingest += time.perf_counter() - t0
        rows.append((scale, nbytes / 1e6, frames, t_raw, t_floor, t_ingest, peak_mb))
        shutil.rmtree(src, ignore_errors=True)
        shutil.rmtree(store, ignore_errors=True)
    print(f"BIWI raw layout, 23370 vertices, {args.subjects} subjects, emotional subset, workers={args.workers}")
    print(f"{'scale':>5} {'.vl MB':>7} {'frames':>7} {'raw read MB/s':>14} {'read+write floor MB/s':>22} {'ingest MB/s':>12} {'ingest fr/s':>12} {'vs raw':>7} {'vs floor':>9} {'peak RSS MB':>12}")
    for scale, mb, frames, t_raw, t_floor, t_ingest, peak in rows:
        print(f"{scale:>5} {mb:7.0f} {frames:7d} {mb / t_raw:14.1f} {mb / t_floor:22.1f} {mb / t_ingest:12.1f} {frames / t_ingest:12.1f} {t_raw / t_ingest:7.2f} {t_floor / t_ingest:9.2f} {peak:12.0f}")
    print("vs raw = ingest / raw-read throughput (issue target >= 0.5); vs floor = ingest / (read + write raw float32 + sync) throughput")
    print("ingest time includes process start-up (~0.5 s), template parsing and the final sync; peak RSS target < 1000 MB at every scale")
    if args.workdir is None:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
