"""Proof that FaceDiffuser learns: synth -> ingest -> split -> train -> sample -> lip error.

For one vertex dataset (synthetic BIWI, reduced mesh, ``biwi-demo``) and one rig dataset (synthetic
BEAT, ``beat-demo``) this script runs the pipeline's own recipe (the library calls ``fdtools demo`` makes), the trainer
and the sampler, evaluates the held-out test split with ``fdtools evaluate``'s code path
(:func:`fdtools.evaluate.lip_error.evaluate_lip_error`) and prints the lip error of

* the trained model driven by the right audio;
* the control *mismatched audio*: the same model driven by another test sequence's audio (cut or
  repeated to the same length), so a model that ignores the audio scores as well with it;
* the baselines: vertex, the subject template repeated over time and the training mean displacement
  added to it; rig, the training mean pose and zeros.

Lip error: vertex LVE (mean over frames of the max squared L2 over lip vertices), rig LBE (mean
per-frame L2 over mouth channels). Target: the right audio >= 30 % below every baseline and clearly
below the mismatched-audio control, with a training run of at most 5 minutes on 2 CPU cores.
Usage: ``python benchmarks/bench_learns.py [--work DIR] [--only beat|biwi] [--threads 2]``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

from fdtools.evaluate.lip_error import margin_words


def prepare(work: Path, pipeline_name: str) -> Path:
    """The pipeline's own recipe (synth -> ingest -> split), exactly as ``fdtools demo`` runs it."""
    from fdtools.demo import prepare_dataset
    from fdtools.pipeline import load_pipeline_document

    store = work / f"{pipeline_name}.zarr"
    prepare_dataset(load_pipeline_document(pipeline_name), work, store, log=lambda msg: print(msg, flush=True))
    return store


SAMPLERS = (("ddim", 20), ("ddpm", None))  # DDIM with 20 respaced steps; ancestral DDPM over every training step


def bench(work: Path, pipeline_name: str, overrides: list[str]) -> dict:
    from fdtools.evaluate.lip_error import evaluate_lip_error
    from fdtools.pipeline import load_pipeline
    from fdtools.train.loop import train

    store = prepare(work, pipeline_name)
    pipe = load_pipeline(pipeline_name, overrides)
    run_dir = work / f"{pipe.name}-run"
    started = time.perf_counter()
    summary = train(pipe, store, run_dir)
    train_s = time.perf_counter() - started
    result = {"pipeline": pipe.name, "train_seconds": round(train_s, 1), "epochs": pipe.train.epochs,
              "best_epoch": summary["best"]["epoch"], "best_val_loss": summary["best"]["value"]}
    result.update(evaluate_lip_error(store, run_dir, pipe, samplers=SAMPLERS, out=work / f"{pipe.name}-evaluation"))
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=None, help="working folder (default: a temporary one, removed afterwards)")
    parser.add_argument("--only", choices=["beat", "biwi"], default=None)
    parser.add_argument("--threads", type=int, default=2, help="torch CPU threads (the target is 2 cores)")
    parser.add_argument("overrides", nargs="*", help="pipeline overrides applied to both runs")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    work = args.work or Path(tempfile.mkdtemp(prefix="fdtools-bench-learns-"))
    work.mkdir(parents=True, exist_ok=True)
    results = []
    try:
        for name in (["biwi-demo"] if args.only != "beat" else []) + (["beat-demo"] if args.only != "biwi" else []):
            result = bench(work, name, args.overrides)
            results.append(result)
            print(json.dumps({k: v for k, v in result.items() if not k.startswith("table_")}, indent=2), flush=True)
    finally:
        if args.work is None:
            shutil.rmtree(work, ignore_errors=True)
    print("\nsummary (lip error on the test split; margin = 1 - model / other)")
    for r in results:
        name = r["metric"]
        for key in [k for k in r if k.startswith("table_")]:
            label = key[len("table_"):]
            against = ", ".join(f"{margin_words(r[k])} {k.split('_vs_')[1].replace('_', ' ')}" for k in r if k.startswith(f"improvement_{label}_vs_"))
            print(f"  {r['pipeline']} [{label}]: {name} {r[f'{name}_{label}']:.4g} ({against}); mismatched audio "
                  f"{r.get(f'{name}_mismatched_audio_{label}', float('nan')):.4g}; baselines "
                  + ", ".join(f"{k[len(name) + 1:-9]} {r[k]:.4g}" for k in r if k.endswith("_baseline"))
                  + f"; trained {r['train_seconds']} s")

if __name__ == "__main__":
    main()
