"""Joint model vs single-dataset models at the same compute: held-out lip error of each head.

One store holds the demo's synthetic BIWI (vertex) and BEAT (rig) datasets, prepared by the demo
pipelines' own recipes. Three runs:

* ``biwi-demo`` and ``beat-demo`` trained as they are (single-dataset models);
* ``joint-demo`` (one trunk, a BIWI and a BEAT head) given the same total compute, counted as
  optimizer steps x batch size (= training windows seen): steps = (items of both single runs) /
  joint batch size, and each head's batch-slot weight is its single run's share of those items, so
  every head sees as many windows as its single-dataset model did.

Each model is scored on its dataset's held-out test split with the demo's lip-error evaluation
(:func:`fdtools.evaluate.lip_error.evaluate_lip_error`: LVE for BIWI, LBE for BEAT, DDIM 20 steps,
seed 0). Target: the joint heads no worse than 10 % above the single-dataset models.

Usage: ``python benchmarks/bench_joint.py [--work DIR] [--scale 1.0] [--threads 2]``
(``--scale`` multiplies every run's epochs, for a quicker look).
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import tempfile
import time
from pathlib import Path

SINGLE = {"biwi": "biwi-demo", "beat": "beat-demo"}
SAMPLERS = (("ddim", 20),)
TARGET = 1.10


def prepare(work: Path) -> Path:
    """Both demo datasets in one store, by the demo pipelines' own recipes (as ``fdtools demo`` does)."""
    from fdtools.demo import prepare_dataset
    from fdtools.pipeline import load_pipeline_document

    store = work / "store.zarr"
    for name in SINGLE.values():
        prepare_dataset(load_pipeline_document(name), work, store, log=lambda msg: print(msg, flush=True))
    return store


def lip_error(result: dict) -> float:
    name = result["metric"]
    return next(v for k, v in result.items() if k.startswith(f"{name}_") and not k.endswith("_baseline"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=None, help="working folder (default: a temporary one, removed afterwards)")
    parser.add_argument("--scale", type=float, default=1.0, help="multiply every run's epochs (1.0 = the demo pipelines' own)")
    parser.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    args = parser.parse_args()
    import torch

    from fdtools.evaluate.lip_error import evaluate_lip_error
    from fdtools.pipeline import load_pipeline
    from fdtools.train.checkpoint import load_checkpoint
    from fdtools.train.loop import train

    torch.set_num_threads(args.threads)
    work = args.work or Path(tempfile.mkdtemp(prefix="fdtools-bench-joint-"))
    work.mkdir(parents=True, exist_ok=True)
    rows = {}
    try:
        store = prepare(work)
        items = {}
        for head, name in SINGLE.items():
            epochs = max(1, round(load_pipeline(name).train.epochs * args.scale))
            pipe = load_pipeline(name, [f"train.epochs={epochs}"])
            started = time.perf_counter()
            summary = train(pipe, store, work / f"{name}-run", resume=(work / f"{name}-run" / "last.pt").is_file())
            items[head] = summary["global_step"] * pipe.train.batch_size
            result = evaluate_lip_error(store, work / f"{name}-run", pipe, samplers=SAMPLERS)
            trained = int(load_checkpoint(work / f"{name}-run" / "last.pt")["epoch"]) + 1  # a reused run may hold more
            rows[head] = {"single": {"pipeline": name, "epochs": trained, "steps": summary["global_step"], "batch_size": pipe.train.batch_size,
                                     "items": items[head], "train_seconds": round(time.perf_counter() - started, 1), **result}}
            print(json.dumps(rows[head]["single"]), flush=True)
        joint_doc = load_pipeline("joint-demo")
        batch = joint_doc.train.batch_size
        epochs = max(1, round(joint_doc.train.epochs * args.scale))
        steps_per_epoch = max(1, math.ceil(sum(items.values()) / batch / epochs))
        overrides = [f"train.epochs={epochs}", f"train.max_steps_per_epoch={steps_per_epoch}"]
        overrides += [f"heads.{head}.weight={items[head] / sum(items.values()):.6f}" for head in SINGLE]
        joint = load_pipeline("joint-demo", overrides)
        run_dir = work / "joint-demo-run"
        started = time.perf_counter()
        summary = train(joint, store, run_dir, resume=(run_dir / "last.pt").is_file())
        joint_seconds = round(time.perf_counter() - started, 1)
        for head in SINGLE:
            result = evaluate_lip_error(store, run_dir, joint.head_pipeline(head), samplers=SAMPLERS, head=head)
            rows[head]["joint"] = {"pipeline": "joint-demo", "epochs": epochs, "steps": summary["global_step"], "batch_size": batch,
                                   "items": summary["global_step"] * batch, "weight": joint.heads[head]["weight"],
                                   "train_seconds": joint_seconds, **result}
            print(json.dumps(rows[head]["joint"]), flush=True)
    finally:
        if args.work is None:
            shutil.rmtree(work, ignore_errors=True)
    print("\nsummary (held-out test split, DDIM 20 steps, seed 0)")
    total_single = sum(r["single"]["items"] for r in rows.values())
    print(f"compute: single runs {' + '.join(str(r['single']['items']) for r in rows.values())} = {total_single} windows; "
          f"joint {next(iter(rows.values()))['joint']['items']} windows ({next(iter(rows.values()))['joint']['steps']} steps x {batch})")
    for head, r in rows.items():
        single, joint_value = lip_error(r["single"]), lip_error(r["joint"])
        ratio = joint_value / single
        print(f"{head}: {r['single']['metric']} single {single:.4g}  joint {joint_value:.4g}  joint/single {ratio:.3f}  "
              f"({'meets' if ratio <= TARGET else 'misses'} the <= {TARGET:.2f} target)")


if __name__ == "__main__":
    main()
