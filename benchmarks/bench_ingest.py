"""Benchmark: BIWI ingest at the full 23370-vertex size against just reading the same .vl files.

For each data scale (1x and 4x by default) it synthesizes a raw BIWI tree, then measures, side by side:
  * raw read: every .vl frame of the ingested (emotional) sequences read into numpy and stacked per
    sequence, in one process — the cost floor of touching the data;
  * ingest: `fdtools ingest biwi --workers N` in a subprocess, end to end (parse, resample audio,
    align, stats, store write, commit), with the peak RSS of its whole process tree (main + workers)
    sampled every 20 ms.
Both read from a warm page cache (the raw read runs first). Throughput is in MB of .vl source per s.

Run:  .venv/bin/python benchmarks/bench_ingest.py [--subjects 2] [--sentences 4] [--seconds 4] [--scales 1,4] [--workers 2]
      .venv/bin/python benchmarks/bench_ingest.py --dask [--dask-workers 1,2,4] [--subjects 2] [--sentences 4]
          Multiface (7306 vertices) through `--executor dask` on a LocalCluster of 1, 2, 4 workers:
          throughput, per-task overhead, CPU seconds, peak RSS per worker, machine load, and an
          estimate of what N machines give on the full release from the measured per-item cost.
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


def machine_load() -> tuple[str, tuple[int, int]]:
    """(load averages, (busy, total) jiffies of all CPUs from /proc/stat) to put next to every figure."""
    loads = " ".join(f"{x:.2f}" for x in os.getloadavg())
    fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    idle = fields[3] + fields[4]  # idle + iowait
    return loads, (sum(fields) - idle, sum(fields))


def busy_fraction(before: tuple[int, int], after: tuple[int, int]) -> float:
    return (after[0] - before[0]) / max(1, after[1] - before[1])


def dask_scaling(args: argparse.Namespace, work: Path) -> None:
    """Multiface at full vertex count through --executor dask on 1, 2, 4 workers: throughput, per-task
    overhead, CPU seconds, peak RSS per worker, and what N machines would give on the full release."""
    import resource

    from distributed import Client, LocalCluster

    from fdtools.ingest import ingest
    from fdtools.synth import full_sizes

    src = work / "multiface"
    shutil.rmtree(src, ignore_errors=True)
    write, _ = get_synth("multiface")
    write(src, subjects=args.subjects, sentences=args.sentences, seconds=args.seconds, vertices=None, seed=0)
    source_mb = sum(p.stat().st_size for p in src.rglob("*") if p.is_file()) / 1e6
    print(f"Multiface synthetic tree: {args.subjects} entities x {args.sentences} sentences x ~{args.seconds:g} s, "
          f"7306 vertices, {source_mb:.0f} MB of OBJ + wav; {os.cpu_count()} CPUs")

    def timed_ingest(store: Path, **kwargs) -> tuple[float, float, object]:
        shutil.rmtree(store, ignore_errors=True)
        cpu0 = resource.getrusage(resource.RUSAGE_SELF)
        t0 = time.perf_counter()
        report = ingest("multiface", src, store, **kwargs)
        wall = time.perf_counter() - t0
        cpu1 = resource.getrusage(resource.RUSAGE_SELF)
        return wall, (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime), report

    loads, stat0 = machine_load()
    wall, cpu, report = timed_ingest(work / "serial.zarr", executor="local")
    items, frames = report.n_sequences, report.n_frames
    serial_item_s = wall / items
    print(f"serial (in process): {wall:.2f} s wall, {cpu:.2f} s CPU for {items} items / {frames} frames: "
          f"{serial_item_s:.3f} s per item, {frames / wall:.0f} frames/s   [load {loads}; machine busy {busy_fraction(stat0, machine_load()[1]):.0%}]")
    rows = []
    for n in args.dask_workers:
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=50) as cluster, \
                Client(cluster) as client:
            pids = client.run(os.getpid)
            procs = {w: psutil.Process(pid) for w, pid in pids.items()}
            client.run(lambda: __import__("fdtools.ingest"))  # imports happen before the clock starts
            # per-task overhead: trivial tasks, submitted and gathered as ingest does (bounded in flight)
            t0 = time.perf_counter()
            client.gather([client.submit(int, i, pure=False) for i in range(args.overhead_tasks)])
            per_task_ms = (time.perf_counter() - t0) / args.overhead_tasks * 1e3
            cpu_before = {w: sum(p.cpu_times()[:2]) for w, p in procs.items()}
            peak = {w: 0 for w in procs}
            done = threading.Event()

            def sample() -> None:
                while not done.is_set():
                    for w, p in procs.items():
                        try:
                            peak[w] = max(peak[w], p.memory_info().rss)
                        except psutil.Error:
                            pass
                    time.sleep(0.02)

            sampler = threading.Thread(target=sample, daemon=True)
            sampler.start()
            loads, stat0 = machine_load()
            wall, client_cpu, _ = timed_ingest(work / f"dask{n}.zarr", scheduler=cluster.scheduler_address)
            busy = busy_fraction(stat0, machine_load()[1])
            done.set()
            sampler.join()
            worker_cpu = sum(sum(p.cpu_times()[:2]) - cpu_before[w] for w, p in procs.items())
            rows.append((n, wall, client_cpu, worker_cpu, per_task_ms, max(peak.values()) / 1e6, loads, busy))
    print(f"{'workers':>7} {'wall s':>7} {'items/s':>8} {'frames/s':>9} {'speed-up':>9} {'client CPU s':>13} {'workers CPU s':>14} "
          f"{'task ms':>8} {'peak RSS/worker MB':>19}  load (1/5/15 min), machine busy")
    for n, wall, client_cpu, worker_cpu, per_task_ms, peak_mb, loads, busy in rows:
        print(f"{n:>7} {wall:7.2f} {items / wall:8.2f} {frames / wall:9.0f} {rows[0][1] / wall:9.2f} {client_cpu:13.2f} {worker_cpu:14.2f} "
              f"{per_task_ms:8.2f} {peak_mb:19.0f}  {loads}, {busy:.0%}")
    print("speed-up is against 1 Dask worker; on this 2-core machine it cannot pass 2 and is flat past 2 workers "
          "(4 workers share 2 cores with the client); each item costs 3 tasks (load, counts, write)")
    # what N machines would give, from the measured CPU cost of one item on one worker: CPU seconds,
    # not wall time, so a loaded machine (shared cores) does not inflate the estimate
    full = full_sizes("multiface")
    full_items = full["subjects"] * full["sentences"]
    n1, wall1, client_cpu1, worker_cpu1 = rows[0][:4]
    cpu_per_item = (client_cpu1 + worker_cpu1) / items
    cpu_per_frame = (client_cpu1 + worker_cpu1) / frames
    mb_per_cpu_s = source_mb / (client_cpu1 + worker_cpu1)
    print(f"\nmeasured on {n1} worker: {cpu_per_item:.3f} CPU s per item (~{args.seconds:g} s take), {cpu_per_frame * 1e3:.2f} CPU ms per frame, "
          f"{mb_per_cpu_s:.1f} MB of OBJ source per CPU s (client + worker)")
    print(f"{'machines x cores':>17} {f'min, synth --full ({full_items} items)':>30} {'h per 10^8 frames':>18} {'h per TB of OBJ':>16}")
    for machines in (1, 4, 16, 64):
        cores = machines * args.cores_per_machine
        print(f"{f'{machines} x {args.cores_per_machine}':>17} {full_items * cpu_per_item / cores / 60:30.1f} {1e8 * cpu_per_frame / cores / 3600:18.1f} "
              f"{1e6 / mb_per_cpu_s / cores / 3600:16.1f}")
    print("assumes linear scaling over cores (measured here only up to this machine's 2 cores), one single-threaded worker per core "
          "and a shared filesystem that keeps up; the client writes only the boundary chunks, tables and stats")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=2)
    ap.add_argument("--sentences", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--scales", default="1,4")
    ap.add_argument("--workers", type=int, default=2)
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
