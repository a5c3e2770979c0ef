"""Which sampler by default: lip error and speed of each sampler on the trained demo models.

For both demo runs (``biwi-demo`` vertex, ``beat-demo`` rig) every test sequence is sampled, under
its own subject, with each sampler setting; the script prints LVE (vertex) or LBE (rig) of each
against the full ancestral DDPM chain (all training steps, the reference's sampler), the ratio, and
the compute time. Same checkpoint (``best.pt``), same seeds, one process.

Usage: ``python benchmarks/bench_sampler_quality.py [--demo demo] [--settings ddpm:all,ddim:20,ddim:10,ddim:5,ddim:20:bf16]
[--seeds 2]``. ``--demo`` is a folder written by ``fdtools demo`` (run first if it has no runs).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np


def parse_setting(text: str) -> tuple[str, int | None, str]:
    parts = text.split(":")
    steps = None if parts[1] == "all" else int(parts[1])
    return parts[0], steps, parts[2] if len(parts) > 2 else "fp32"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--demo", type=Path, default=Path("demo"))
    parser.add_argument("--settings", default="ddpm:all,ddim:20,ddim:10,ddim:5,ddim:20:bf16")
    parser.add_argument("--seeds", type=int, default=2, help="samples per sequence (seeds 0..n-1), averaged")
    args = parser.parse_args()

    import fdtools
    from fdtools.metrics import rig as rig_metrics
    from fdtools.metrics import vertex as vertex_metrics
    from fdtools.splits import member_name

    settings = [parse_setting(s) for s in args.settings.split(",")]
    for pipeline in ("biwi-demo", "beat-demo"):
        run_dir = args.demo / "runs" / pipeline
        if not (run_dir / "best.pt").is_file():
            raise SystemExit(f"{run_dir}: no trained run; run `fdtools demo --out {args.demo}` first")
        run = fdtools.load_run(run_dir, "best")
        ds = fdtools.open_store(args.demo / "store.zarr")[run.dataset]
        split = run.meta["split"]
        names = list(dict.fromkeys(member_name(m) for m in ds.splits[split["scheme"]][split["test"]]))
        seqs = [ds.sequence(n) for n in names]
        stride = int(run.meta["frame_stride"])
        gts = [s.frames[::stride] for s in seqs]
        if run.kind == "vertex":
            lips = ds.regions["lips"]
            metric, label = (lambda preds: vertex_metrics.lve(preds, gts, lips)), "LVE"
        else:
            mouth = ds.region_channels("mouth")
            metric, label = (lambda preds: rig_metrics.lbe(preds, gts, mouth)), "LBE"
        print(f"{pipeline}: {len(seqs)} test sequences, {sum(len(g) for g in gts) / run.fps:.0f} s of audio, {args.seeds} seed(s); best.pt")
        reference = None
        for sampler, steps, precision in settings:
            values, started = [], time.perf_counter()
            for seed in range(args.seeds):
                preds = [run.sample(s.audio, subject=s.subject if s.subject in run.train_subjects else None, template=s.template,
                                    n_frames=len(g), sampler=sampler, steps=steps, seed=seed, precision=precision)[0]
                         for s, g in zip(seqs, gts)]
                values.append(metric(preds))
            seconds = time.perf_counter() - started
            value = float(np.mean(values))
            reference = value if reference is None else reference
            name = f"{sampler}{steps or 'all'}{'' if precision == 'fp32' else ' ' + precision}"
            print(f"  {name:12s} {label} {value:.5g}  ({value / reference:.3f} x {settings[0][0]}{settings[0][1] or 'all'})  "
                  f"{seconds:.1f} s compute")


if __name__ == "__main__":
    main()
