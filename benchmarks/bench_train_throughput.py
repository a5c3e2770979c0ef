"""Training throughput: the batched loop vs a reference-style loop, same model, same data, one run.

* **batched** (fdtools): frozen HuBERT front end cached in the store once (``fdtools features``),
  random windows, batch ``--batch`` with padding masks;
* **reference-style**: batch 1 and the speech encoder recomputed on the raw audio at every step
  (what the FaceDiffuser reference does), the same windows otherwise.

Both use one FaceDiffuser model configuration (``beat-demo`` sizes) and one randomly initialised
HuBERT (no weights can be downloaded; ``--hubert base`` builds a HuBERT-base-sized one, ``small`` a
6-layer 384-wide one). Prints sequences/s for both and the ratio; the one-off cache cost is printed too.
Usage: ``python benchmarks/bench_train_throughput.py [--steps 30] [--batch 16] [--hubert small] [--threads 2]``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

import torch

HUBERT_SIZES = {
    "small": dict(hidden_size=384, num_hidden_layers=6, num_attention_heads=6, intermediate_size=1536),
    "base": dict(hidden_size=768, num_hidden_layers=12, num_attention_heads=12, intermediate_size=3072),
}


def build_store(work: Path, sequences: int, seconds: float) -> Path:
    from fdtools.ingest import ingest
    from fdtools.store import open_store
    from fdtools.synth import get_synth

    write, _ = get_synth("beat")
    write(work / "src", subjects=2, sentences=sequences // 2, seconds=seconds, vertices=None, seed=0)
    ingest("beat", work / "src", work / "store.zarr")
    ds = open_store(work / "store.zarr", mode="r+")["beat"]
    ds.write_split("bench", {"train": ds.sequences}, params={}, seed=None)
    return work / "store.zarr"


def measure(trainer, steps: int, batch_size: int) -> float:
    """Sequences per second over ``steps`` optimizer steps (after 2 warm-up steps), data loading included."""
    from fdtools.train.data import collate
    from fdtools.train.distributed import epoch_indices

    data = trainer.train_data
    trainer.model.train()
    done, started, epoch = 0, None, 0
    while True:
        data.set_epoch(epoch)
        order = epoch_indices(len(data), seed=0, epoch=epoch, rank=0, world_size=1)
        loader = torch.utils.data.DataLoader(torch.utils.data.Subset(data, order), batch_size=batch_size, collate_fn=collate, drop_last=True)
        for batch in loader:
            trainer.train_step(batch)
            done += 1
            if done == 2:
                started = time.perf_counter()
            if done == steps + 2:
                return steps * batch_size / (time.perf_counter() - started)
        epoch += 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30, help="timed optimizer steps per loop")
    parser.add_argument("--batch", type=int, default=16, help="batch size of the batched loop")
    parser.add_argument("--window", type=int, default=90, help="window length in frames (both loops)")
    parser.add_argument("--hubert", choices=sorted(HUBERT_SIZES), default="small")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    import transformers

    from fdtools.pipeline import load_pipeline
    from fdtools.train.loop import Trainer

    work = Path(tempfile.mkdtemp(prefix="fdtools-bench-throughput-"))
    try:
        store = build_store(work, sequences=32, seconds=6.0)
        torch.manual_seed(0)
        hub = work / "hubert"
        transformers.HubertModel(transformers.HubertConfig(**HUBERT_SIZES[args.hubert])).save_pretrained(hub)
        common = ["split.scheme=bench", "split.val=null", f"audio.encoder=hubert:{hub}", "audio.options={freeze: all}",
                  f"train.window_frames={args.window}", "train.device=cpu"]
        started = time.perf_counter()
        batched = Trainer(load_pipeline("beat-demo", common + [f"train.batch_size={args.batch}", "audio.cache=true"]), store, work / "a")
        cache_s = time.perf_counter() - started
        reference = Trainer(load_pipeline("beat-demo", common + ["train.batch_size=1", "audio.cache=false"]), store, work / "b")
        n_params = sum(p.numel() for p in batched.model.parameters() if p.requires_grad)
        fast = measure(batched, args.steps, args.batch)
        slow = measure(reference, args.steps, 1)
        result = {"hubert": args.hubert, "threads": args.threads, "window_frames": args.window, "batch": args.batch,
                  "trainable_params": n_params, "feature_cache_seconds": round(cache_s, 2),
                  "batched_sequences_per_s": round(fast, 2), "reference_sequences_per_s": round(slow, 2), "speedup": round(fast / slow, 2)}
        print(json.dumps(result, indent=2))
        print(f"\nbatched (cached encoder, batch {args.batch}): {fast:.2f} seq/s; reference-style (batch 1, encoder every step): "
              f"{slow:.2f} seq/s; ratio {fast / slow:.1f}x")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
