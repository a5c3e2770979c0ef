"""Training throughput in seconds of training audio per wall second: fdtools vs a reference-style loop.

Every side trains the same model (one pipeline's sizes) on the same synthetic store with the same
randomly initialised HuBERT-base-sized encoder (no weights can be downloaded; the architecture, not
the weights, sets the cost). The sides differ only in what the words below say:

* **reference-style**: batch 1, the speech encoder recomputed on the raw audio at every step (what
  the FaceDiffuser reference does; with ``freeze: paper`` its CNN is frozen with
  ``_freeze_parameters()`` as the reference does);
* **batching alone**: batch ``--batch`` of padded windows, encoder still run on raw audio each step;
* **caching alone**: batch 1, the frozen front end read from the store cache (``fdtools features``);
* **fdtools**: both (what ``fdtools train`` does).

Two encoder settings are measured: ``freeze: paper`` (the paper pipelines: CNN, feature projection
and layers 0-1 frozen, layers 2-11 trained; the CNN output is cached, the transformer runs every step)
and ``freeze: all`` (nothing in the encoder trained; its whole output is cached).

Timing: the sides run *interleaved* in one process (one batched step, then as many batch-1 steps as
the batch is large, side after side, round after round), so a machine shared with other work slows
every side alike. Progress = real (unpadded) motion frames / fps per wall second, data loading
included. The one-off cost of filling the cache is measured and amortised over ``--epochs`` epochs
(default: the pipeline's own epoch count) of a dataset of the synthetic store's size; it scales
with the dataset exactly as an epoch does, so the amortised figure does not depend on that size.

Usage: ``python benchmarks/bench_train_throughput.py [--dataset biwi beat] [--rounds 3] [--batch 8]
[--freeze paper all] [--sides ...] [--hubert base] [--threads 2] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import gc
import json
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

HUBERT_SIZES = {
    "base": dict(hidden_size=768, num_hidden_layers=12, num_attention_heads=12, intermediate_size=3072),  # hubert-base-ls960
    "small": dict(hidden_size=384, num_hidden_layers=6, num_attention_heads=6, intermediate_size=1536),
}
# Paper sizes: pipeline, stored fps, channels, sequence lengths (s). BIWI sentences are 3-6 s of
# 23370-vertex meshes at 25 fps; BEAT takes are minutes of 51 ARKit channels at 60 fps (30 fps trained).
DATASETS = {
    "biwi": dict(pipeline="biwi", kind="vertex", fps=25.0, n_vertices=23370, seconds=(3.2, 3.8, 4.4, 5.0, 5.6, 4.1, 3.5, 4.8)),
    "beat": dict(pipeline="beat", kind="rig", fps=60.0, n_channels=51, seconds=(45.0, 60.0, 50.0, 55.0)),
}
SIDES = ("reference-style", "batching alone", "caching alone", "fdtools")


def build_store(work: Path, name: str) -> Path:
    """A store of random frames and audio with the dataset's real sizes (written directly, no synth)."""
    from fdtools.formats.base import DatasetDescription, SourceSequence
    from fdtools.rigs.arkit import ARKIT_51
    from fdtools.store import DatasetWriter

    spec = DATASETS[name]
    rng = np.random.default_rng(0)
    subjects = ("S1", "S2")
    if spec["kind"] == "vertex":
        v = spec["n_vertices"]
        desc = DatasetDescription(kind="vertex", fps=spec["fps"], units="mm", source_format="bench", n_vertices=v,
                                  faces=np.array([[i, i + 1, i + 2] for i in range(v - 2)]), topology_id=f"bench_{v}",
                                  templates={s: rng.normal(size=(v, 3)).astype(np.float32) for s in subjects},
                                  regions={})
        n_channels = 3 * v
    else:
        names = list(ARKIT_51)[: spec["n_channels"]]
        desc = DatasetDescription(kind="rig", fps=spec["fps"], units="unitless", source_format="bench", channel_names=names,
                                  channel_groups={"mouth": names[:10]})
        n_channels = len(names)
    store = work / "store.zarr"
    with DatasetWriter(store, name, desc, provenance={"command": "bench_train_throughput"}, resume_key="bench") as writer:
        for i, seconds in enumerate(spec["seconds"]):
            n = int(seconds * spec["fps"])
            frames = rng.normal(0, 0.01, (n, n_channels)).astype(np.float32)
            if spec["kind"] == "vertex":
                frames += desc.templates[subjects[i % 2]].reshape(1, -1)
            audio = (0.1 * rng.standard_normal(int(round(n * 16000 / spec["fps"])))).astype(np.float32)
            writer.add(SourceSequence(name=f"{subjects[i % 2]}_{i:02d}", subject=subjects[i % 2], sentence=f"{i:02d}", frames=frames,
                                      fps=spec["fps"], source_file=f"bench/{i}", source_sha256=f"{i:064x}", audio=audio,
                                      audio_source_rate=16000, labels={},
                                      timestamps=np.arange(n) / spec["fps"] if spec["kind"] == "rig" else None))
    from fdtools.store import open_store

    ds = open_store(store, mode="r+")[name]
    ds.write_split("bench", {"train": ds.sequences}, params={}, seed=None)
    return store


class Side:
    """One side: a trainer (cached or raw audio) driven at one batch size, timed step by step."""

    def __init__(self, label: str, trainer, batch_size: int) -> None:
        from fdtools.train.data import collate

        self.label, self.trainer, self.batch_size = label, trainer, batch_size
        self.collate = collate
        self.seconds = self.audio_s = 0.0
        self.steps = 0
        self._epoch = 0
        self._batches = iter(())

    def _next_batch(self):
        from fdtools.train.distributed import epoch_indices

        for _ in range(2):
            try:
                return next(self._batches)
            except StopIteration:
                data = self.trainer.train_data
                data.set_epoch(self._epoch)
                order = epoch_indices(len(data), seed=0, epoch=self._epoch, rank=0, world_size=1)
                loader = torch.utils.data.DataLoader(torch.utils.data.Subset(data, order), batch_size=self.batch_size,
                                                     collate_fn=self.collate, drop_last=True)
                self._batches, self._epoch = iter(loader), self._epoch + 1
        raise RuntimeError("the training split yields no full batch")

    def step(self, timed: bool = True) -> None:
        started = time.perf_counter()
        batch = self._next_batch()  # data loading counts
        self.trainer.train_step(batch)
        if timed:
            self.seconds += time.perf_counter() - started
            self.audio_s += float(batch["lengths"].sum()) / float(batch["fps"])
            self.steps += 1

    @property
    def audio_per_s(self) -> float:
        return self.audio_s / self.seconds if self.seconds else float("nan")


def run_setting(store: Path, work: Path, dataset: str, freeze: str, hub: Path, args) -> dict:
    from fdtools.pipeline import load_pipeline
    from fdtools.train.loop import Trainer

    spec = DATASETS[dataset]
    common = ["split.scheme=bench", "split.val=null", f"audio.encoder=hubert:{hub}", f"audio.options={{freeze: {freeze}, spec_augment: false}}",
              "train.device=cpu", "train.num_workers=0"]
    from fdtools.audio.encoders import get_encoder
    from fdtools.audio.features import compute_features
    from fdtools.store import open_store

    # the one-off cost: encoding every sequence of the store with the frozen front end, once
    encoder = get_encoder(f"hubert:{hub}", freeze=freeze, spec_augment=False)
    ds = open_store(store, mode="r+")[dataset]
    dataset_audio_s = sum(ds.sequence(n).duration for n in ds.sequences)
    started = time.perf_counter()
    compute_features(ds, encoder)
    cache_s = time.perf_counter() - started
    del encoder
    cached = Trainer(load_pipeline(spec["pipeline"], common + ["audio.cache=true"]), store, work / f"{freeze}-cached")
    assert cached.feature_key is not None, "the trainer did not find the cache just written"
    raw = Trainer(load_pipeline(spec["pipeline"], common + ["audio.cache=false"]), store, work / f"{freeze}-raw")
    b = args.batch
    sides = {"reference-style": Side("reference-style", raw, 1), "batching alone": Side("batching alone", raw, b),
             "caching alone": Side("caching alone", cached, 1), "fdtools": Side("fdtools", cached, b)}
    sides = {label: side for label, side in sides.items() if label in args.sides}
    for side in sides.values():  # warm-up (allocations, first-call overheads), not timed
        side.step(timed=False)
    for _ in range(args.rounds):
        for side in sides.values():
            for _ in range(b // side.batch_size):
                side.step()
    epochs = args.epochs or cached.cfg.epochs
    ref = sides["reference-style"].audio_per_s
    out = {"dataset": dataset, "freeze": freeze, "pipeline": spec["pipeline"], "batch": b, "rounds": args.rounds,
           "window_frames": cached.cfg.window_frames, "motion_fps": cached.fps,
           "trainable_params": sum(p.numel() for p in cached.model.parameters() if p.requires_grad),
           "feature_cache": {"one_off_s": round(cache_s, 2), "dataset_audio_s": round(dataset_audio_s, 1),
                             "one_off_s_per_audio_s": round(cache_s / dataset_audio_s, 4), "amortised_over_epochs": epochs},
           "sides": {}}
    for label, side in sides.items():
        rate = side.audio_per_s
        entry = {"batch": side.batch_size, "cached": side.trainer is cached, "timed_steps": side.steps, "audio_s": round(side.audio_s, 1),
                 "wall_s": round(side.seconds, 1), "audio_s_per_s": round(rate, 3), "vs_reference": round(rate / ref, 2)}
        if side.trainer is cached:
            # one epoch covers about the dataset's audio; the cache is filled once for all epochs
            amortised = epochs * dataset_audio_s / (epochs * dataset_audio_s / rate + cache_s)
            entry.update({"amortised_audio_s_per_s": round(amortised, 3), "amortised_vs_reference": round(amortised / ref, 2)})
        out["sides"][label] = entry
    del sides, cached, raw
    gc.collect()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", nargs="+", choices=sorted(DATASETS), default=["biwi", "beat"])
    parser.add_argument("--freeze", nargs="+", choices=("paper", "all"), default=["paper", "all"])
    parser.add_argument("--rounds", type=int, default=3, help="timed rounds; a round is one batched step or `batch` batch-1 steps per side")
    parser.add_argument("--batch", type=int, default=8, help="batch size of the batched sides (the paper pipelines use 8)")
    parser.add_argument("--epochs", type=int, default=None, help="epochs the cache cost is amortised over (default: the pipeline's)")
    parser.add_argument("--sides", nargs="+", choices=SIDES, default=list(SIDES), help="which sides to run (reference-style is always run)")
    parser.add_argument("--hubert", choices=sorted(HUBERT_SIZES), default="base")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--json", type=Path, default=None, help="also write the results to this file")
    args = parser.parse_args()
    args.sides = ["reference-style", *(s for s in args.sides if s != "reference-style")]
    torch.set_num_threads(args.threads)
    import transformers

    results = []
    for dataset in args.dataset:
        work = Path(tempfile.mkdtemp(prefix=f"fdtools-bench-throughput-{dataset}-"))
        try:
            store = build_store(work, dataset)
            torch.manual_seed(0)
            hub = work / "hubert"
            transformers.HubertModel(transformers.HubertConfig(**HUBERT_SIZES[args.hubert])).save_pretrained(hub)
            for freeze in args.freeze:
                result = run_setting(store, work, dataset, freeze, hub, args)
                results.append(result)
                _print(result, args)
        finally:
            shutil.rmtree(work, ignore_errors=True)
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


def _print(result: dict, args) -> None:
    print(f"\n{result['dataset']} sizes ({result['pipeline']} pipeline: window {result['window_frames']} frames at {result['motion_fps']:g} fps), "
          f"HuBERT-{args.hubert} with freeze: {result['freeze']}, {args.threads} threads, sides interleaved, {result['rounds']} rounds:")
    cache = result["feature_cache"]
    for label, side in result["sides"].items():
        line = (f"  {label:16s} batch {side['batch']:2d}, {'cached front end' if side['cached'] else 'raw audio       '}: "
                f"{side['audio_s_per_s']:7.3f} training audio-s/s = {side['vs_reference']:5.2f}x reference-style")
        if "amortised_audio_s_per_s" in side:
            line += f"; with the one-off cache over {cache['amortised_over_epochs']} epochs {side['amortised_audio_s_per_s']:.3f} ({side['amortised_vs_reference']:.2f}x)"
        print(line)
    print(f"  one-off cache: {cache['one_off_s']} s for {cache['dataset_audio_s']} s of audio")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
