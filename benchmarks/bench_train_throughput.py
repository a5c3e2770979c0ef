"""Training throughput in seconds of training audio per second: the fdtools pipelines vs a reference-style loop.

Every side trains the same model sizes on the same synthetic store with the same randomly initialised
HuBERT-sized encoder (no weights can be downloaded; the architecture, not the weights, sets the
cost). The first four sides train the paper pipeline (``pipelines/<dataset>.yaml``) and differ only
in what the words below say:

* **reference-style**: batch 1, the speech encoder recomputed on the raw audio at every step (what
  the FaceDiffuser reference does; with ``freeze: paper`` its CNN is frozen with
  ``_freeze_parameters()`` as the reference does);
* **batching alone**: batch ``--batch`` of padded windows, encoder still run on raw audio each step;
* **caching alone**: batch 1, the frozen front end read from the store cache (``fdtools features``);
* **fdtools**: both;
* **fast pipeline**: what ``fdtools train pipelines/<dataset>-fast.yaml`` does: that file read through
  the project's pipeline loader, so its batch size, freeze, precision, windows and model options
  (printed, with every setting that differs from the paper pipeline) are the ones trained. It runs
  in the setting whose freeze is its own; its ratio to reference-style is the headline.

Two encoder settings are measured for the paper-pipeline sides: ``freeze: paper`` (CNN, feature
projection and layers 0-1 frozen, layers 2-11 trained; the CNN output is cached, the transformer runs
every step) and ``freeze: all`` (nothing in the encoder trained; its whole output is cached).

Data: the store has the dataset's sizes (BIWI: eight 3-6 s sentences of 23370 vertices at 25 fps;
BEAT: four 45-60 s takes of 51 ARKit channels at 60 fps, trained at 30). Each pipeline trains on the
members its split scheme would give: whole sequences, or, where the scheme cuts clips (the paper BEAT
pipeline's ``beat-clip``, ``clip_seconds: 10``), 10 s clips of each take with the tail dropped, as the
reference trains. Whole 45-60 s takes would give four items, and a batch of 8 with ``drop_last``
none at all; the clips give 20, so every side steps on full batches (checked before timing).
``--smoke`` shrinks the store (fewer vertices, shorter sequences, still full batches) for a quick check.

Timing (the shared harness, benchmarks/_timing.py): the sides run interleaved in one process, in ABBA
order over ``--rounds`` rounds; a block is as many steps as make up the largest batch (one batched
step, or eight batch-1 steps). Every round runs each side once with one torch thread and once with
``--threads``. Per side, the medians of its clean blocks, per second of training audio (real,
unpadded motion frames / fps), data loading included:

* **CPU**: CPU seconds of this process in the one-thread blocks: hardly moved by other work on the
  machine, the figure to compare across runs on a shared machine;
* **wall**: wall seconds in the ``--threads`` blocks;
* **others**: the share of the machine other processes used during a block; blocks where it exceeds
  ``--max-others`` are flagged and left out of the medians (the table says how many).

The one-off cost of filling the cache (wall, ``--threads`` threads) is amortised over ``--epochs``
epochs (default: the side's pipeline's epoch count) of a dataset of the synthetic store's size; it
scales with the dataset exactly as an epoch does, so the amortised figure does not depend on that size.

Usage: ``python benchmarks/bench_train_throughput.py [--dataset biwi beat] [--rounds 3] [--batch 8]
[--freeze paper all] [--sides ...] [--hubert base] [--threads 2] [--smoke] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import gc
import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
import torch

from _timing import NOTE_HEADER, abba_rounds, format_table, load_line, summarize, timed_block

HUBERT_SIZES = {
    "base": dict(hidden_size=768, num_hidden_layers=12, num_attention_heads=12, intermediate_size=3072),  # hubert-base-ls960
    "small": dict(hidden_size=384, num_hidden_layers=6, num_attention_heads=6, intermediate_size=1536),
}
# Paper sizes: stored fps, channels, sequence lengths (s). BIWI sentences are 3-6 s of 23370-vertex
# meshes at 25 fps; BEAT takes are minutes of 51 ARKit channels at 60 fps (30 fps trained).
DATASETS = {
    "biwi": dict(kind="vertex", fps=25.0, n_vertices=23370, seconds=(3.2, 3.8, 4.4, 5.0, 5.6, 4.1, 3.5, 4.8)),
    "beat": dict(kind="rig", fps=60.0, n_channels=51, seconds=(45.0, 60.0, 50.0, 55.0)),
}
# --smoke: small enough for a quick check, large enough for full batches of 8 (8 sentences; 8 clips of 10 s)
SMOKE = {"biwi": dict(n_vertices=500, seconds=(1.2, 1.4, 1.6, 1.8, 1.3, 1.5, 1.7, 1.9)), "beat": dict(seconds=(20.5, 21.0, 20.5, 21.0))}
SIDES = ("reference-style", "batching alone", "caching alone", "fdtools", "fast pipeline")


def build_store(work: Path, name: str, spec: dict) -> Path:
    """A store of random frames and audio with the dataset's sizes (written directly, no synth)."""
    from fdtools.formats.base import DatasetDescription, SourceSequence
    from fdtools.rigs.arkit import ARKIT_51
    from fdtools.store import DatasetWriter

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
    return store


def write_bench_split(store: Path, dataset: str, pipe) -> tuple[str, str]:
    """Split scheme ``bench-<pipeline>``: every sequence for training, cut into the clips the pipeline's
    own scheme trains on where it has ``clip_seconds`` (beat-clip: the tail under one clip dropped).
    Returns the scheme and what its members are."""
    from fdtools.splits.members import format_member
    from fdtools.store import open_store

    ds = open_store(store, mode="r+")[dataset]
    clip = (pipe.split.params or {}).get("clip_seconds")
    members = []
    for name in ds.sequences:
        if clip:
            seq = ds.sequence(name)
            members += [format_member(name, k * clip, (k + 1) * clip) for k in range(seq.n_frames // int(round(clip * seq.fps)))]
        else:
            members.append(name)
    scheme = f"bench-{pipe.name}"
    ds.write_split(scheme, {"train": members}, params={}, seed=None)
    return scheme, f"{len(members)} {f'{clip:g} s clips' if clip else 'whole sequences'}"


def differences(paper, fast) -> list[str]:
    """``section.key value`` for every training-relevant setting of ``fast`` that differs from ``paper``."""
    a, b = paper.to_dict(), fast.to_dict()
    out = []
    for section in ("audio", "model", "diffusion", "train"):
        for key in sorted(set(a[section]) | set(b[section])):
            if a[section].get(key) != b[section].get(key):
                out.append(f"{section}.{key} {b[section].get(key)}")
    return out


class Side:
    """One side: a trainer (cached or raw audio) driven at one batch size, step by step."""

    def __init__(self, label: str, trainer, batch_size: int, freeze: str, members: str) -> None:
        if len(trainer.train_data) < batch_size:
            raise SystemExit(f"{label}: {len(trainer.train_data)} training items cannot fill a batch of {batch_size}")
        self.label, self.trainer, self.batch_size, self.freeze, self.members = label, trainer, batch_size, freeze, members
        self.cached = trainer.feature_key is not None
        self.steps = 0
        self._epoch = 0
        self._batches = iter(())

    def _next_batch(self):
        from fdtools.train.data import collate
        from fdtools.train.distributed import epoch_indices

        try:
            return next(self._batches)
        except StopIteration:  # a new epoch, as fdtools train orders it (drop_last: full batches only)
            data = self.trainer.train_data
            data.set_epoch(self._epoch)
            order = epoch_indices(len(data), seed=0, epoch=self._epoch, rank=0, world_size=1)
            loader = torch.utils.data.DataLoader(torch.utils.data.Subset(data, order), batch_size=self.batch_size,
                                                 collate_fn=collate, drop_last=True)
            self._batches, self._epoch = iter(loader), self._epoch + 1
            return next(self._batches)

    def run(self, steps: int, count: bool = True) -> float:
        """Train ``steps`` steps (data loading included); the seconds of real training audio they covered."""
        audio_s = 0.0
        for _ in range(steps):
            batch = self._next_batch()
            self.trainer.train_step(batch)
            audio_s += float(batch["lengths"].sum()) / float(batch["fps"])
        self.steps += steps if count else 0
        return audio_s

    def config(self, steps_per_block: int, threads: list[int]) -> str:
        cfg, pipe = self.trainer.cfg, self.trainer.pipeline
        window = f"{cfg.window_frames}-frame windows (windows_per_take {cfg.windows_per_take})" if cfg.window_frames else "each member whole"
        precision = str(self.trainer.autocast_dtype).replace("torch.", "") if self.trainer.autocast_dtype else "fp32"
        return (f"pipeline {pipe.name}, batch {self.batch_size}, freeze {self.freeze}, "
                f"{'cached front end' if self.cached else 'encoder on raw audio every step'}, members {self.members}, "
                f"{len(self.trainer.train_data)} items per epoch, {window} at {self.trainer.fps:g} fps, "
                f"{steps_per_block} step(s) per block, {self.steps} timed steps, precision {precision} (train.amp {cfg.amp}), "
                f"torch threads {' and '.join(map(str, threads))}, {cfg.epochs} epochs")


def run_setting(store: Path, work: Path, dataset: str, freeze: str, hub: Path, args) -> dict:
    from fdtools.audio.encoders import get_encoder
    from fdtools.audio.features import compute_features
    from fdtools.pipeline import load_pipeline
    from fdtools.store import open_store
    from fdtools.train.loop import Trainer

    paper_pipe, fast_pipe = load_pipeline(dataset), load_pipeline(f"{dataset}-fast")
    fast_freeze = fast_pipe.audio.options.get("freeze", "paper")  # the HuBERT encoders' default
    wanted = [s for s in args.sides if s != "fast pipeline" or fast_freeze == freeze]
    common = ["split.val=null", f"audio.encoder=hubert:{hub}", "train.device=cpu", "train.num_workers=0"]
    scheme, members = write_bench_split(store, dataset, paper_pipe)
    paper = common + [f"split.scheme={scheme}", f"audio.options={{freeze: {freeze}, spec_augment: false}}"]
    blocks, load = [], load_line(args.max_others)

    # the one-off cost: encoding every sequence of the store with the frozen front end, once
    torch.set_num_threads(args.threads)
    encoder = get_encoder(f"hubert:{hub}", freeze=freeze, spec_augment=False)
    ds = open_store(store, mode="r+")[dataset]
    dataset_audio_s = sum(ds.sequence(n).duration for n in ds.sequences)
    with timed_block("feature cache", blocks, limit=args.max_others):
        compute_features(ds, encoder)
    del encoder
    cached = Trainer(load_pipeline(dataset, paper + ["audio.cache=true"]), store, work / f"{freeze}-cached")
    assert cached.feature_key is not None, "the trainer did not find the cache just written"
    raw = Trainer(load_pipeline(dataset, paper + ["audio.cache=false"]), store, work / f"{freeze}-raw")
    b = args.batch
    plan = {"reference-style": (raw, 1, freeze, members), "batching alone": (raw, b, freeze, members),
            "caching alone": (cached, 1, freeze, members), "fdtools": (cached, b, freeze, members)}
    if "fast pipeline" in wanted:
        fast_scheme, fast_members = write_bench_split(store, dataset, fast_pipe)
        fast = Trainer(load_pipeline(f"{dataset}-fast", common + [f"split.scheme={fast_scheme}"]), store, work / f"{freeze}-fast")
        # the cache filled above is the one it reads, so the one-off cost amortised for it is the same
        assert fast.feature_key in (None, cached.feature_key), "the fast pipeline's encoder cache differs from the measured one"
        plan["fast pipeline"] = (fast, fast.cfg.batch_size, fast_freeze, fast_members)
    sides = {label: Side(label, *plan[label]) for label in wanted}
    per_block = max(side.batch_size for side in sides.values())
    steps = {label: max(1, per_block // side.batch_size) for label, side in sides.items()}
    threads = sorted({1, args.threads})
    for side in sides.values():  # warm-up (allocations, first-call overheads), not timed
        side.run(1, count=False)
    for order in abba_rounds(list(sides), args.rounds):
        for n in threads:
            torch.set_num_threads(n)
            for label in order:
                with timed_block(f"{label}@{n}", blocks, limit=args.max_others, steps=steps[label]) as info:
                    info["audio_s"] = sides[label].run(steps[label])
    torch.set_num_threads(args.threads)

    cache = summarize("feature cache", blocks)
    out = {"dataset": dataset, "freeze": freeze, "pipeline": paper_pipe.name, "rounds": args.rounds, "threads": threads,
           "window_frames": cached.cfg.window_frames, "motion_fps": cached.fps, "load": load,
           "trainable_params": sum(p.numel() for p in cached.model.parameters() if p.requires_grad),
           "feature_cache": {"wall_s": round(cache.wall_s, 2), "cpu_s": round(cache.cpu_s, 2), "others": cache.others_median,
                             "dataset_audio_s": round(dataset_audio_s, 1), "wall_s_per_audio_s": round(cache.wall_s / dataset_audio_s, 4)},
           "sides": {}, "blocks": [vars(blk) for blk in blocks]}
    if "fast pipeline" in sides:
        out["fast_differs"] = differences(paper_pipe, fast_pipe)
    elif "fast pipeline" in args.sides:
        out["fast_skipped"] = f"fast pipeline not run here: {fast_pipe.name} trains with freeze {fast_freeze} (add --freeze {fast_freeze})"
    for label, side in sides.items():
        cpu = summarize(f"{label}@1", blocks, per="audio_s")
        wall = summarize(f"{label}@{args.threads}", blocks, per="audio_s")
        epochs = args.epochs or side.trainer.cfg.epochs
        entry = {"config": side.config(steps[label], threads), "batch": side.batch_size, "cached": side.cached, "timed_steps": side.steps,
                 "epochs": epochs, "cpu": cpu, "wall": wall,
                 "audio_s_per_cpu_s": 1 / cpu.cpu_s, "audio_s_per_s": 1 / wall.wall_s}
        if side.cached:
            # one epoch covers about the dataset's audio; the cache is filled once for all epochs
            entry["amortised_audio_s_per_s"] = epochs * dataset_audio_s / (epochs * dataset_audio_s * wall.wall_s + cache.wall_s)
        out["sides"][label] = entry
    ref = out["sides"]["reference-style"]
    for entry in out["sides"].values():
        entry["vs_reference_cpu"] = entry["audio_s_per_cpu_s"] / ref["audio_s_per_cpu_s"]
        entry["vs_reference_wall"] = entry["audio_s_per_s"] / ref["audio_s_per_s"]
        if "amortised_audio_s_per_s" in entry:
            entry["amortised_vs_reference_wall"] = entry["amortised_audio_s_per_s"] / ref["audio_s_per_s"]
    del sides, plan, cached, raw
    gc.collect()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", nargs="+", choices=sorted(DATASETS), default=["biwi", "beat"])
    parser.add_argument("--freeze", nargs="+", choices=("paper", "all"), default=["paper", "all"])
    parser.add_argument("--rounds", type=int, default=3, help="ABBA rounds; a round is one block per side and thread setting")
    parser.add_argument("--batch", type=int, default=8, help="batch size of the batched paper-pipeline sides (the -fast pipelines use 8)")
    parser.add_argument("--epochs", type=int, default=None, help="epochs the cache cost is amortised over (default: each side's pipeline's)")
    parser.add_argument("--sides", nargs="+", choices=SIDES, default=list(SIDES), help="which sides to run (reference-style is always run)")
    parser.add_argument("--hubert", choices=sorted(HUBERT_SIZES), default="base")
    parser.add_argument("--threads", type=int, default=2, help="torch threads of the wall-time blocks (CPU-second blocks use 1)")
    parser.add_argument("--max-others", type=float, default=0.25, help="flag blocks where other processes used more of the machine")
    parser.add_argument("--smoke", action="store_true", help="a small store (fewer vertices, shorter sequences), for a quick check")
    parser.add_argument("--json", type=Path, default=None, help="also write the results, every timed block included, to this file")
    args = parser.parse_args()
    args.sides = ["reference-style", *(s for s in args.sides if s != "reference-style")]
    import transformers

    results = []
    for dataset in args.dataset:
        spec = {**DATASETS[dataset], **(SMOKE[dataset] if args.smoke else {})}
        work = Path(tempfile.mkdtemp(prefix=f"fdtools-bench-throughput-{dataset}-"))
        try:
            store = build_store(work, dataset, spec)
            torch.manual_seed(0)
            hub = work / "hubert"
            transformers.HubertModel(transformers.HubertConfig(**HUBERT_SIZES[args.hubert])).save_pretrained(hub)
            for freeze in args.freeze:
                result = run_setting(store, work, dataset, freeze, hub, args)
                result["store"] = {"sequences": len(spec["seconds"]), "seconds": list(spec["seconds"]), "smoke": args.smoke}
                results.append(result)
                _print(result, args)
        finally:
            shutil.rmtree(work, ignore_errors=True)
    if args.json:
        args.json.write_text(json.dumps(results, indent=2, default=vars) + "\n")  # Summary dataclasses as their fields


def _print(result: dict, args) -> None:
    cache = result["feature_cache"]
    print(f"\n{result['dataset']} sizes{' (--smoke)' if args.smoke else ''}, {result['store']['sequences']} sequences of "
          f"{min(result['store']['seconds']):g}-{max(result['store']['seconds']):g} s; HuBERT-{args.hubert} (random weights); "
          f"paper-pipeline sides with freeze: {result['freeze']}; sides interleaved, ABBA over {result['rounds']} round(s); "
          f"CPU s with 1 torch thread, wall with {args.threads}; {result['load']}")
    for label, side in result["sides"].items():
        print(f"  {label}: {side['config']}")
    if "fast_differs" in result:
        print(f"  fast pipeline differs from {result['pipeline']} in: {', '.join(result['fast_differs'])}")
    if "fast_skipped" in result:
        print(f"  {result['fast_skipped']}")
    rows = []
    for label, side in result["sides"].items():
        for figure, summary, rate, ratio in (("CPU", side["cpu"], side["audio_s_per_cpu_s"], side["vs_reference_cpu"]),
                                             ("wall", side["wall"], side["audio_s_per_s"], side["vs_reference_wall"])):
            amortised = ""
            if figure == "wall" and "amortised_audio_s_per_s" in side:
                amortised = f"{side['amortised_audio_s_per_s']:.3f} ({side['amortised_vs_reference_wall']:.2f}x, {side['epochs']} epochs)"
            rows.append([label, figure, "1" if figure == "CPU" else str(args.threads), f"{rate:.3f}", f"{ratio:.2f}x", amortised, *summary.cells()])
    print(format_table(["side", "figure", "threads", "audio-s per s", "vs reference-style", "cache amortised (wall)", *NOTE_HEADER], rows,
                       align="llrrrlrr"))
    print(f"  one-off cache: {cache['wall_s']} s wall, {cache['cpu_s']} s CPU for {cache['dataset_audio_s']} s of audio")
    if "fast pipeline" in result["sides"]:
        fast, ref = result["sides"]["fast pipeline"], result["sides"]["reference-style"]

        def loaded(figure: str) -> str:  # a ratio taken from blocks that were all measured under load
            return " (from flagged blocks)" if fast[figure].contaminated or ref[figure].contaminated else ""

        print(f"  headline: fast pipeline vs reference-style {fast['vs_reference_cpu']:.2f}x in CPU s (1 thread){loaded('cpu')}, "
              f"{fast['vs_reference_wall']:.2f}x in wall ({args.threads} thread(s)){loaded('wall')}"
              + (f", {fast['amortised_vs_reference_wall']:.2f}x with the one-off cache amortised" if "amortised_vs_reference_wall" in fast else ""))
    print("JSON " + json.dumps({k: v for k, v in result.items() if k != "blocks"}, default=vars))


if __name__ == "__main__":
    main()
