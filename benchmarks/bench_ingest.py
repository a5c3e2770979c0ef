"""Benchmark: BIWI ingest at the full 23370-vertex size against just reading the same .vl files.

For each data scale (1x and 4x by default) it synthesizes a raw BIWI tree, then measures, side by side:
  * raw read: every .vl frame of the ingested (emotional) sequences read into numpy and stacked per
    sequence, in one process — the cost floor of touching the data;
  * read + write floor: the same frames read and written as raw float32 files, then ``os.sync()`` —
    what any converter pays;
  * ingest: `fdtools ingest biwi --workers N` in a subprocess, end to end (parse, resample audio,
    align, stats, store write, commit, and the final ``os.sync()``), with the peak RSS of its whole
    process tree (main + workers) sampled every 20 ms.
All read from a warm page cache (the tree is read once, untimed, before the timed blocks).
Throughput is in MB of .vl source per s.

Timing (the shared harness, benchmarks/_timing.py): every run of a side is one timed block; the sides
run in ABBA order over ``--rounds`` rounds. Per side, the medians of its clean blocks: wall seconds
(the throughput is computed from them), CPU seconds (user + system; for ingest, of the subprocess and
every descendant, its forkserver pool workers included, so it is the work done whatever the
load) and *others*, the share of the machine other processes used during the block; blocks where
others exceed ``--max-others`` are flagged and left out of the medians.

Run:  .venv/bin/python benchmarks/bench_ingest.py [--subjects 2] [--sentences 4] [--seconds 4] [--scales 1,4] [--workers 2] [--rounds 2]
      .venv/bin/python benchmarks/bench_ingest.py --dask [--dask-workers 1,2,4] [--subjects 2] [--sentences 4]
          Multiface (7306 vertices) through `--executor dask` on a LocalCluster of 1, 2, 4 workers,
          serial in-process ingest beside them, sides in ABBA order over ``--rounds``: throughput,
          per-task overhead, CPU seconds of the client and of the workers (read from the live worker
          processes, which outlast the block), peak RSS per worker, others' share, and an estimate of
          what N machines give on the full release from the measured CPU cost per item.
Targets (issue 3): ingest >= 0.5x raw-read throughput with 2 workers; peak RSS < 1 GB, flat from 1x to 4x.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import psutil

from _timing import NOTE_HEADER, abba, format_table, load_line, summarize, timed_block, used_blocks
from fdtools.synth import get_synth


def raw_read(src: Path) -> tuple[int, int]:
    """Read every emotional sequence's .vl frames into one array per sequence; (bytes, frames)."""
    nbytes = frames = 0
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
    return nbytes, frames


def write_floor(src: Path, out: Path) -> None:
    """Just write the same frames as raw float32 files and sync: what any converter pays."""
    out.mkdir(parents=True, exist_ok=True)
    for seq_dir in sorted(src.glob("faces/*/e*")):
        files = sorted(seq_dir.glob("frame_*.vl"))
        frames = np.stack([np.frombuffer(f.read_bytes(), "<f4", offset=4) for f in files])
        frames.tofile(out / f"{seq_dir.parent.name}_{seq_dir.name}.f32")
    os.sync()


class PeakRSS:
    """Peak resident memory of processes, sampled every 20 ms in a thread: per process, or of the sum of a tree."""

    def __init__(self, processes, tree: bool = False) -> None:
        self.processes, self.tree = processes, tree
        self.peak = {key: 0 for key in processes}
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)

    def _sample(self) -> None:
        while not self._done.is_set():
            for key, proc in self.processes.items():
                try:
                    members = [proc] + (proc.children(recursive=True) if self.tree else [])
                    self.peak[key] = max(self.peak[key], sum(p.memory_info().rss for p in members if p.is_running()))
                except psutil.Error:
                    pass
            time.sleep(0.02)

    def __enter__(self) -> "PeakRSS":
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._done.set()
        self._thread.join()


def ingest_with_peak_rss(src: Path, store: Path, workers: int) -> float:
    """Run the CLI ingest in a subprocess, then sync; the peak RSS of its process tree in MB."""
    fdtools = Path(sys.executable).with_name("fdtools")
    proc = subprocess.Popen([str(fdtools), "ingest", "biwi", str(src), "--out", str(store), "--workers", str(workers), "--json"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    with PeakRSS({"tree": psutil.Process(proc.pid)}, tree=True) as rss:
        _, err = proc.communicate()
    if proc.returncode:
        raise SystemExit(f"ingest failed: {err.decode()[-2000:]}")
    os.sync()  # the floor is measured to disk, so the ingest is too
    return rss.peak["tree"] / 1e6


def dask_scaling(args: argparse.Namespace, work: Path) -> None:
    """Multiface at full vertex count, serially in process and through --executor dask on 1, 2, 4 workers:
    throughput, per-task overhead, CPU seconds, peak RSS per worker, and what N machines would give."""
    from distributed import Client, LocalCluster

    from fdtools.ingest import ingest
    from fdtools.synth import full_sizes

    src = work / "multiface"
    shutil.rmtree(src, ignore_errors=True)
    write, _ = get_synth("multiface")
    write(src, subjects=args.subjects, sentences=args.sentences, seconds=args.seconds, vertices=None, seed=0)
    source_mb = sum(p.stat().st_size for p in src.rglob("*") if p.is_file()) / 1e6
    sides = ["serial"] + [f"dask {n}" for n in args.dask_workers]
    print(f"Multiface synthetic tree: {args.subjects} entities x {args.sentences} sentences x ~{args.seconds:g} s, "
          f"7306 vertices, {source_mb:.0f} MB of OBJ + wav; sides {', '.join(sides)} in ABBA order over {args.rounds} round(s); "
          f"{load_line(args.max_others)}")
    blocks, peaks, counts = [], {side: 0 for side in sides}, {}
    for side in abba(sides, args.rounds):
        store = work / "store.zarr"
        shutil.rmtree(store, ignore_errors=True)
        if side == "serial":
            with timed_block(side, blocks, limit=args.max_others):
                report = ingest("multiface", src, store, executor="local")
            counts = {"items": report.n_sequences, "frames": report.n_frames}
            continue
        n = int(side.split()[1])
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=50) as cluster, \
                Client(cluster) as client:
            procs = {w: psutil.Process(pid) for w, pid in client.run(os.getpid).items()}
            client.run(lambda: __import__("fdtools.ingest"))  # imports happen before the clock starts

            def workers_cpu() -> float:  # the workers outlive the block, so os.times never sees them
                return sum(sum(p.cpu_times()[:2]) for p in procs.values())

            # per-task overhead: trivial tasks, submitted and gathered as ingest does (bounded in flight)
            with timed_block(f"tasks {side}", blocks, limit=args.max_others, extra_cpu=workers_cpu, tasks=args.overhead_tasks):
                client.gather([client.submit(int, i, pure=False) for i in range(args.overhead_tasks)])
            with PeakRSS(procs) as rss, timed_block(side, blocks, limit=args.max_others, extra_cpu=workers_cpu):
                ingest("multiface", src, store, scheduler=cluster.scheduler_address)
            peaks[side] = max(peaks[side], *rss.peak.values())
    items, frames = counts["items"], counts["frames"]
    summary = {side: summarize(side, blocks) for side in sides}
    first = summary[sides[1]] if len(sides) > 1 else None
    rows = []
    for side in sides:
        s = summary[side]
        workers = statistics.median(b.info.get("extra_cpu_s", 0.0) for b in used_blocks(side, blocks))
        dask_side = side != "serial"
        rows.append([side, f"{s.wall_s:.2f}", f"{items / s.wall_s:.2f}", f"{frames / s.wall_s:.0f}",
                     f"{first.wall_s / s.wall_s:.2f}" if dask_side else "", f"{s.cpu_s - workers:.2f}", f"{workers:.2f}" if dask_side else "",
                     f"{summarize(f'tasks {side}', blocks, per='tasks').wall_s * 1e3:.2f}" if dask_side else "",
                     f"{peaks[side] / 1e6:.0f}" if dask_side else "", *s.cells()])
    print(format_table(["executor", "wall s", "items/s", "frames/s", "speed-up", "client CPU s", "workers CPU s", "task ms",
                        "peak RSS/worker MB", *NOTE_HEADER], rows))
    print(f"{items} items / {frames} frames; speed-up is against {sides[1] if first else 'the first Dask side'}; on this "
          f"{os.cpu_count()}-CPU machine it cannot pass {os.cpu_count()} and is flat past it (the workers share the cores with the client); "
          "each item costs 3 tasks (load, counts, write)")
    if first is None:
        return
    # what N machines would give, from the measured CPU cost of one item (client + workers): CPU
    # seconds, not wall time, so a loaded machine (shared cores) does not inflate the estimate
    full = full_sizes("multiface")
    full_items = full["subjects"] * full["sentences"]
    cpu_per_item, cpu_per_frame, mb_per_cpu_s = first.cpu_s / items, first.cpu_s / frames, source_mb / first.cpu_s
    print(f"\nmeasured on {sides[1]}: {cpu_per_item:.3f} CPU s per item (~{args.seconds:g} s take), {cpu_per_frame * 1e3:.2f} CPU ms per frame, "
          f"{mb_per_cpu_s:.1f} MB of OBJ source per CPU s (client + worker)")
    rows = []
    for machines in (1, 4, 16, 64):
        cores = machines * args.cores_per_machine
        rows.append([f"{machines} x {args.cores_per_machine}", f"{full_items * cpu_per_item / cores / 60:.1f}",
                     f"{1e8 * cpu_per_frame / cores / 3600:.1f}", f"{1e6 / mb_per_cpu_s / cores / 3600:.1f}"])
    print(format_table(["machines x cores", f"min, synth --full ({full_items} items)", "h per 10^8 frames", "h per TB of OBJ"], rows, align="rrrr"))
    print("assumes linear scaling over cores (measured here only up to this machine's cores), one single-threaded worker per core "
          "and a shared filesystem that keeps up; the client writes only the boundary chunks, tables and stats")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=2)
    ap.add_argument("--sentences", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--scales", default="1,4")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=2, help="ABBA rounds: every side runs once per round")
    ap.add_argument("--max-others", type=float, default=0.25, help="flag blocks where other processes used more of the machine")
    ap.add_argument("--workdir", type=Path, default=None)
    ap.add_argument("--dask", action="store_true", help="Multiface through --executor dask on --dask-workers instead (needs fdtools[dask]).")
    ap.add_argument("--dask-workers", default="1,2,4")
    ap.add_argument("--overhead-tasks", type=int, default=200)
    ap.add_argument("--cores-per-machine", type=int, default=32, help="for the N-machine estimate")
    args = ap.parse_args()
    work = Path(args.workdir or tempfile.mkdtemp(prefix="fdtools-bench-ingest-"))
    if args.dask:
        args.dask_workers = [int(n) for n in args.dask_workers.split(",")]
        try:
            dask_scaling(args, work)
        finally:
            if args.workdir is None:
                shutil.rmtree(work, ignore_errors=True)
        return
    write, _ = get_synth("biwi")
    sides = ["raw read", "read+write floor", "ingest"]
    print(f"BIWI raw layout, 23370 vertices, {args.subjects} subjects, emotional subset, workers={args.workers}; sides in ABBA order over "
          f"{args.rounds} round(s); {load_line(args.max_others)}")
    rows, ratios = [], []
    for scale in (int(s) for s in args.scales.split(",")):
        src, store, floor = work / f"biwi_x{scale}", work / f"store_x{scale}.zarr", work / "floor"
        shutil.rmtree(src, ignore_errors=True)
        write(src, subjects=args.subjects, sentences=args.sentences * scale, seconds=args.seconds, vertices=None, seed=0)
        nbytes, frames = raw_read(src)  # untimed: warms the page cache for every side
        blocks, peak_mb = [], 0.0
        for side in abba(sides, args.rounds):
            shutil.rmtree(store, ignore_errors=True)
            shutil.rmtree(floor, ignore_errors=True)
            os.sync()  # earlier dirty pages are not this side's to flush
            # ingest runs in a subprocess with pool workers: children=True counts their CPU
            with timed_block(side, blocks, limit=args.max_others, children=side == "ingest"):
                if side == "raw read":
                    raw_read(src)
                elif side == "read+write floor":
                    write_floor(src, floor)
                else:
                    peak_mb = max(peak_mb, ingest_with_peak_rss(src, store, args.workers))
        mb = nbytes / 1e6
        summary = {side: summarize(side, blocks) for side in sides}
        for side, s in summary.items():
            rows.append([f"{scale}", f"{mb:.0f}", f"{frames}", side, f"{s.wall_s:.2f}", f"{s.cpu_s:.2f}", f"{mb / s.wall_s:.1f}",
                         f"{frames / s.wall_s:.1f}", f"{peak_mb:.0f}" if side == "ingest" else "", *s.cells()])
        t_raw, t_floor, t_ingest = (summary[side].wall_s for side in sides)
        ratios.append(f"x{scale}: ingest / raw-read throughput {t_raw / t_ingest:.2f} (target >= 0.5), ingest / floor {t_floor / t_ingest:.2f}; "
                      f"ingest peak RSS {peak_mb:.0f} MB (target < 1000)")
        shutil.rmtree(src, ignore_errors=True)
        shutil.rmtree(store, ignore_errors=True)
        shutil.rmtree(floor, ignore_errors=True)
    print(format_table(["scale", ".vl MB", "frames", "side", "wall s", "CPU s", "MB/s", "frames/s", "peak RSS MB", *NOTE_HEADER], rows,
                       align="rrrlrrrrrrr"))
    for line in ratios:
        print(line)
    print("throughputs from the median wall time of the clean blocks; ingest time includes process start-up (~0.5 s), "
          "template parsing and the final sync; the floor = read + write raw float32 + sync")
    if args.workdir is None:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
