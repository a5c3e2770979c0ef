"""Joint model vs single-dataset models at the same compute, and fine-tuning a new rig from the joint trunk.

One store holds the demo's synthetic BIWI (vertex) and BEAT (rig) datasets, prepared by the demo
pipelines' own recipes, and a synthetic UUDaMM ("Ray" rig, 192 Maya channels, 30 fps) as the new rig.

**Part 1, equal compute** (per training seed). Three runs:

* ``biwi-demo`` and ``beat-demo`` trained as they are (single-dataset models);
* ``joint-demo`` (one trunk, a BIWI and a BEAT head) given the same total compute, counted as
  optimizer steps x batch size (= training windows seen): steps = (items of both single runs) /
  joint batch size, and each head's batch-slot weight is its single run's share of those items, so
  every head sees as many windows as its single-dataset model did.

Each model is scored on its dataset's held-out test split with the demo's lip-error evaluation
(:func:`fdtools.evaluate.lip_error.evaluate_lip_error`: LVE for BIWI, LBE for BEAT, DDIM 20 steps,
seed 0). Target: the joint heads no worse than 10 % above the single-dataset models.

**Part 2, fine-tuning curve** (new-rig training seeds ``--finetune-seeds``, every one from seed 0's joint run). The new rig's recipe is ``beat-demo``'s model and
training settings with a linear x_t encoder (``--init`` needs an x_t projection). Its single-dataset
model trains from scratch on the whole training split (S optimizer steps). Then, for growing
budgets of training data (whole training sequences, the two actors in turn, so every budget from
16 s has both actors the test split conditions on), two models train for the
same S steps on only that data: one whose trunk starts from the seed-0 joint run (``train --init``),
one from scratch. All are scored on the same held-out test split (LBE). The curve says how many
minutes of the new rig's data the joint trunk needs to reach the single-dataset model's lip error.

Usage: ``python benchmarks/bench_joint.py [--work DIR] [--scale 1.0] [--seeds 0,1,2] [--budgets 16,32,64,128]
[--finetune-seeds 0,1,2] [--no-finetune] [--threads 2]`` (``--scale`` multiplies every run's epochs, for a quicker look;
``--seeds`` repeats part 1 per training seed on the same data; ``--budgets`` are seconds of new-rig
training data).
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import shutil
import statistics
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

SINGLE = {"biwi": "biwi-demo", "beat": "beat-demo"}
SAMPLERS = (("ddim", 20),)
TARGET = 1.10
NEW_RIG = "maya"
NEW_RIG_SYNTH = {"format": "maya", "options": {"subjects": 2, "sentences": 15, "seconds": 8.0, "seed": 0}}


def log(message: str) -> None:
    print(message, flush=True)


def new_rig_document() -> dict[str, Any]:
    """The new rig's recipe: beat-demo's model and training, on synthetic UUDaMM, with a linear x_t encoder."""
    from fdtools.pipeline import load_pipeline_document

    doc = copy.deepcopy(load_pipeline_document("beat-demo"))
    doc.update(name="uudamm-demo", description="B-FaceDiffuser on a small synthetic UUDaMM (Ray rig) set, the new rig of bench_joint.",
               dataset=NEW_RIG, synth=copy.deepcopy(NEW_RIG_SYNTH), ingest={"format": "maya", "options": {}})
    doc["model"]["noise_encoder"] = "linear"
    return doc


def prepare(work: Path) -> Path:
    """The demo's two datasets and the new rig in one store, by the pipelines' own recipes (as ``fdtools demo`` does)."""
    from fdtools.demo import prepare_dataset
    from fdtools.pipeline import load_pipeline_document

    store = work / "store.zarr"
    for doc in [load_pipeline_document(name) for name in SINGLE.values()] + [new_rig_document()]:
        prepare_dataset(doc, work, store, log=log)
    return store


def lip_error(result: dict) -> float:
    name = result["metric"]
    return next(v for k, v in result.items() if k.startswith(f"{name}_") and not k.endswith("_baseline") and "mismatched" not in k)


def trained(pipe: Any, store: Path, run_dir: Path, init: Path | None = None) -> tuple[dict[str, Any], float]:
    """Train (or resume) ``run_dir``; returns the summary and the wall seconds of this call."""
    from fdtools.train.loop import train

    started = time.perf_counter()
    summary = train(pipe, store, run_dir, resume=(run_dir / "last.pt").is_file(), init=init)
    return summary, round(time.perf_counter() - started, 1)


def score(pipe: Any, store: Path, run_dir: Path, head: str | None = None) -> dict[str, Any]:
    from fdtools.evaluate.lip_error import evaluate_lip_error

    result = evaluate_lip_error(store, run_dir, pipe, samplers=SAMPLERS, head=head)
    return {k: v for k, v in result.items() if not k.startswith(("table_", "plots_", "report_"))}


def equal_compute(store: Path, work: Path, scale: float, seed: int) -> dict[str, dict[str, Any]]:
    """Part 1 for one training seed: rows[head] = {"single": ..., "joint": ...}."""
    from fdtools.pipeline import load_pipeline

    rows: dict[str, dict[str, Any]] = {}
    items = {}
    for head, name in SINGLE.items():
        epochs = max(1, round(load_pipeline(name).train.epochs * scale))
        pipe = load_pipeline(name, [f"train.epochs={epochs}", f"train.seed={seed}"])
        summary, seconds = trained(pipe, store, work / f"{name}-seed{seed}")
        items[head] = summary["global_step"] * pipe.train.batch_size
        rows[head] = {"single": {"pipeline": name, "seed": seed, "epochs": epochs, "steps": summary["global_step"], "batch_size": pipe.train.batch_size,
                                 "items": items[head], "train_seconds": seconds, **score(pipe, store, work / f"{name}-seed{seed}")}}
        log(json.dumps(rows[head]["single"]))
    joint_doc = load_pipeline("joint-demo")
    batch = joint_doc.train.batch_size
    epochs = max(1, round(joint_doc.train.epochs * scale))
    steps_per_epoch = max(1, math.ceil(sum(items.values()) / batch / epochs))
    overrides = [f"train.epochs={epochs}", f"train.max_steps_per_epoch={steps_per_epoch}", f"train.seed={seed}"]
    overrides += [f"heads.{head}.weight={items[head] / sum(items.values()):.6f}" for head in SINGLE]
    joint = load_pipeline("joint-demo", overrides)
    run_dir = work / f"joint-demo-seed{seed}"
    summary, seconds = trained(joint, store, run_dir)
    for head in SINGLE:
        rows[head]["joint"] = {"pipeline": "joint-demo", "seed": seed, "epochs": epochs, "steps": summary["global_step"], "batch_size": batch,
                               "items": summary["global_step"] * batch, "weight": joint.heads[head]["weight"], "train_seconds": seconds,
                               **score(joint.head_pipeline(head), store, run_dir, head=head)}
        log(json.dumps(rows[head]["joint"]))
    return rows


def subset_split(store: Path, seconds: float | None) -> tuple[str, float, int]:
    """A split of the new rig with its random split's val/test and ``seconds`` of its training sequences
    (None: all of them), taking the actors in turn; returns (split name, seconds of training data, sequences)."""
    from itertools import zip_longest

    import yaml

    from fdtools import open_store
    from fdtools.splits import split_dataset
    from fdtools.train.data import resolve_split

    ds = open_store(store, mode="r+")[NEW_RIG]
    train_members = resolve_split(ds, "random", "train")
    by_subject: dict[str, list[str]] = {}
    for member in train_members:
        by_subject.setdefault(str(ds.row(member)["subject"]), []).append(member)
    order = [m for group in zip_longest(*by_subject.values()) for m in group if m is not None]
    chosen, total = [], 0.0
    for member in order:
        if seconds is not None and total >= seconds - 1e-6:
            break
        chosen.append(member)
        total += ds.row(member)["frame_count"] / ds.fps
    name = f"finetune-{'all' if seconds is None else f'{seconds:g}s'}"
    if name not in ds.splits:
        doc = {"version": 1, "name": name, "dataset": NEW_RIG,
               "splits": {"train": chosen, "val": resolve_split(ds, "random", "val"), "test": resolve_split(ds, "random", "test")}}
        path = store.parent / f"{name}.yaml"
        path.write_text(yaml.safe_dump(doc))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            split_dataset(ds, "file", params={"path": str(path)}, name=name)
    return name, total, len(chosen)


def finetune_curve(store: Path, work: Path, joint_run: Path, scale: float, budgets: list[float], seed: int = 0) -> dict[str, Any]:
    """Part 2 for one new-rig training seed: the new rig from scratch on all its data, then init-from-joint
    vs scratch per data budget at equal steps."""
    from fdtools import open_store
    from fdtools.pipeline import pipeline_from_dict
    from fdtools.train.data import resolve_split

    base = new_rig_document()
    base["train"]["epochs"] = max(1, round(base["train"]["epochs"] * scale))
    base["train"]["seed"] = seed

    def pipeline_for(split: str, epochs: int, max_steps: int | None = None) -> Any:
        doc = copy.deepcopy(base)
        doc["split"] = {"scheme": split, "train": "train", "val": "val", "test": "test"}
        doc["train"]["epochs"] = epochs
        if max_steps is not None:
            doc["train"]["max_steps_per_epoch"] = max_steps
        return pipeline_from_dict(doc)

    full_split, full_seconds, full_n = subset_split(store, None)
    pipe = pipeline_for(full_split, base["train"]["epochs"])
    summary, seconds = trained(pipe, store, work / f"newrig-full-scratch-seed{seed}")
    steps = int(summary["global_step"])
    single = {"train_seconds_of_data": round(full_seconds, 1), "sequences": full_n, "steps": steps, "train_seconds": seconds,
              **score(pipe, store, work / f"newrig-full-scratch-seed{seed}")}
    log(json.dumps({"seed": seed, "new_rig_single": single}))
    points = []
    for budget in budgets:
        split, data_seconds, n = subset_split(store, budget)
        if data_seconds >= full_seconds - 1e-6:
            continue
        ds = open_store(store)[NEW_RIG]
        windows = len(_windows(ds, resolve_split(ds, split, "train"), pipe))
        per_epoch = max(1, math.ceil(windows / pipe.train.batch_size))
        epochs = max(1, math.ceil(steps / per_epoch))
        point: dict[str, Any] = {"train_seconds_of_data": round(data_seconds, 1), "sequences": n, "epochs": epochs}
        for label, init in (("init_from_joint", joint_run), ("scratch", None)):
            run_dir = work / f"newrig-{split}-{label}-seed{seed}"
            sub = pipeline_for(split, epochs, max_steps=per_epoch)
            summary, seconds = trained(sub, store, run_dir, init=init)
            point[label] = {"steps": summary["global_step"], "train_seconds": seconds, **score(sub, store, run_dir)}
        log(json.dumps({"seed": seed, "budget": budget, **point}))
        points.append(point)
    return {"single": single, "points": points}


def _windows(ds: Any, members: list[str], pipe: Any) -> list[str]:
    from fdtools.train.data import frame_stride, windows_per_member

    return windows_per_member(ds, members, pipe.train.window_frames, frame_stride(ds.fps, pipe.train.motion_fps), pipe.train.windows_per_take)


def report_equal_compute(per_seed: dict[int, dict[str, dict[str, Any]]]) -> None:
    log("\npart 1: joint vs single-dataset models at equal compute (held-out test split, DDIM 20 steps, sampling seed 0)")
    ratios: dict[str, list[float]] = {head: [] for head in SINGLE}
    for seed, rows in per_seed.items():
        first = next(iter(rows.values()))
        log(f"training seed {seed}: compute: single runs {' + '.join(str(r['single']['items']) for r in rows.values())} = "
            f"{sum(r['single']['items'] for r in rows.values())} windows; joint {first['joint']['items']} windows "
            f"({first['joint']['steps']} steps x {first['joint']['batch_size']})")
        for head, r in rows.items():
            single, joint_value = lip_error(r["single"]), lip_error(r["joint"])
            ratios[head].append(joint_value / single)
            log(f"  {head}: {r['single']['metric']} single {single:.4g}  joint {joint_value:.4g}  joint/single {joint_value / single:.3f}")
    for head, values in ratios.items():
        mean = statistics.fmean(values)
        spread = f" (sd {statistics.stdev(values):.3f}, worst {max(values):.3f})" if len(values) > 1 else ""
        log(f"{head}: joint/single mean over {len(values)} seed(s) {mean:.3f}{spread}: "
            f"{'meets' if max(values) <= TARGET else 'misses'} the <= {TARGET:.2f} target on {'every seed' if len(values) > 1 else 'this seed'}")


def report_curve(curves: dict[int, dict[str, Any]]) -> None:
    """Per data budget: each seed's LBE of the joint-trunk and scratch models, and their means over seeds."""
    seeds = list(curves)
    first = curves[seeds[0]]
    targets = [lip_error(c["single"]) for c in curves.values()]
    target = statistics.fmean(targets)
    log(f"\npart 2: fine-tuning the new rig ({NEW_RIG}, 192 channels) for {first['single']['steps']} steps, new-rig training seeds "
        f"{', '.join(map(str, seeds))}; single-dataset model on all {first['single']['train_seconds_of_data'] / 60:.2f} min "
        f"({first['single']['sequences']} sequences): LBE {' / '.join(f'{t:.3g}' for t in targets)} (mean {target:.3g})")
    log("| new-rig data | sequences | LBE, trunk from joint (per seed; mean) | LBE, from scratch (per seed; mean) | joint-init mean / single-all mean |")
    log("|---|---|---|---|---|")
    reached = None
    for i, p in enumerate(first["points"]):
        init = [lip_error(c["points"][i]["init_from_joint"]) for c in curves.values()]
        scratch = [lip_error(c["points"][i]["scratch"]) for c in curves.values()]
        if reached is None and statistics.fmean(init) <= target:
            reached = p["train_seconds_of_data"]
        log(f"| {p['train_seconds_of_data'] / 60:.2f} min | {p['sequences']} | {' / '.join(f'{v:.3g}' for v in init)}; {statistics.fmean(init):.3g} "
            f"| {' / '.join(f'{v:.3g}' for v in scratch)}; {statistics.fmean(scratch):.3g} | {statistics.fmean(init) / target:.3f} |")
    log(f"| {first['single']['train_seconds_of_data'] / 60:.2f} min (all) | {first['single']['sequences']} | - | {target:.3g} | - |")
    log(f"mean over seeds: the joint trunk reaches the single-dataset model's LBE with {reached / 60:.2f} min of the new rig's data" if reached is not None
        else "mean over seeds: no budget below the full training split reached the single-dataset model's LBE from the joint trunk")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=None, help="working folder (default: a temporary one, removed afterwards)")
    parser.add_argument("--scale", type=float, default=1.0, help="multiply every run's epochs (1.0 = the demo pipelines' own)")
    parser.add_argument("--seeds", default="0", help="training seeds of part 1, comma-separated (part 2 uses seed 0's joint run)")
    parser.add_argument("--budgets", default="16,32,64,128", help="seconds of new-rig training data per fine-tuning point, comma-separated")
    parser.add_argument("--finetune-seeds", default="0", help="new-rig training seeds of part 2, comma-separated (every one starts from seed 0's joint run)")
    parser.add_argument("--no-finetune", action="store_true", help="skip part 2 (the fine-tuning curve)")
    parser.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    seeds = [int(s) for s in args.seeds.split(",")]
    if not args.no_finetune and 0 not in seeds:
        seeds.insert(0, 0)
    work = args.work or Path(tempfile.mkdtemp(prefix="fdtools-bench-joint-"))
    work.mkdir(parents=True, exist_ok=True)
    try:
        store = prepare(work)
        per_seed = {seed: equal_compute(store, work, args.scale, seed) for seed in seeds}
        budgets = [float(b) for b in args.budgets.split(",")]
        curves = {} if args.no_finetune else {seed: finetune_curve(store, work, work / "joint-demo-seed0", args.scale, budgets, seed)
                                              for seed in (int(s) for s in args.finetune_seeds.split(","))}
        (work / "results.json").write_text(json.dumps({"equal_compute": per_seed, "finetune": curves}, indent=2, default=str))
    finally:
        if args.work is None:
            shutil.rmtree(work, ignore_errors=True)
    report_equal_compute(per_seed)
    if curves:
        report_curve(curves)


if __name__ == "__main__":
    main()
