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
BEAT: four 45-60 s takes of 51 ARKit channels at 60 fps, trained at 30), with synthetic speech and
motion that follows it (the synth trees' speech, face and rig models), plus held-out sequences (BIWI
two sentences, BEAT one take) that only ``--budget`` uses. Each pipeline trains on the members its
split scheme would give: whole sequences, or, where the scheme cuts clips (the paper BEAT
pipeline's ``beat-clip``, ``clip_seconds: 10``), 10 s clips of each take with the tail dropped, as the
reference trains. Whole 45-60 s takes would give four items, and a batch of 8 with ``drop_last``
none at all; the clips give 20, so every side steps on full batches (checked before timing).
``--smoke`` shrinks the store (fewer vertices, shorter sequences, still full batches) for a quick check.

Learning per second (``--budget S``): speed that learns worse does not count, so reference-style and
the fast pipeline are also trained from their initial weights for the same S wall seconds each
(``--threads`` threads; the fast pipeline's one-off feature cache is charged to its S; two halves
per side, run A B B A) and scored on the held-out sequences, cut into the paper pipeline's clips,
the same for both: the mean squared error, in the data's own units, of the clean frames each model
predicts at four fixed timesteps with fixed noise. The two pipelines train in different spaces
(raw against standardised, absolute against template-relative), so their own validation losses
cannot be compared; this error can. The training mean pose's error is printed beside it.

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
[--freeze paper all] [--sides ...] [--hubert base] [--threads 2] [--budget S] [--smoke] [--json FILE]``.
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

from _timing import NOTE_HEADER, abba_rounds, format_table, load_line, summarize, timed_block

HUBERT_SIZES = {
    "base": dict(hidden_size=768, num_hidden_layers=12, num_attention_heads=12, intermediate_size=3072),  # hubert-base-ls960
    "small": dict(hidden_size=384, num_hidden_layers=6, num_attention_heads=6, intermediate_size=1536),
}
# Paper sizes: stored fps, channels, sequence lengths (s). BIWI sentences are 3-6 s of 23370-vertex
# meshes at 25 fps; BEAT takes are minutes of 51 ARKit channels at 60 fps (30 fps trained).
DATASETS = {
    "biwi": dict(kind="vertex", fps=25.0, n_vertices=23370, seconds=(3.2, 3.8, 4.4, 5.0, 5.6, 4.1, 3.5, 4.8), val_seconds=(4.0, 4.6)),
    "beat": dict(kind="rig", fps=60.0, n_channels=51, seconds=(45.0, 60.0, 50.0, 55.0), val_seconds=(50.0,)),
}
# --smoke: small enough for a quick check, large enough for full batches of 8 (8 sentences; 8 clips of 10 s)
SMOKE = {"biwi": dict(n_vertices=500, seconds=(1.2, 1.4, 1.6, 1.8, 1.3, 1.5, 1.7, 1.9), val_seconds=(1.5, 1.6)),
         "beat": dict(seconds=(20.5, 21.0, 20.5, 21.0), val_seconds=(20.5,))}
SIDES = ("reference-style", "batching alone", "caching alone", "fdtools", "fast pipeline")


def build_store(work: Path, name: str, spec: dict) -> Path:
    """A store with the dataset's sizes whose motion follows its audio (the synth trees' speech and face
    models, written directly), so that the ``--budget`` comparison has something to learn. Sequences
    listed in ``val_seconds`` are held out for it; throughput trains on ``seconds`` only."""
    from fdtools.formats.base import DatasetDescription, SourceSequence
    from fdtools.rigs.arkit import ARKIT_51
    from fdtools.store import DatasetWriter
    from fdtools.synth.face_model import procedural_face_model
    from fdtools.synth.rig_model import RigStyle, arkit_weights
    from fdtools.synth.signals import SpeakerStyle, perform

    rng = np.random.default_rng(0)
    subjects = ("S1", "S2")
    styles = {s: SpeakerStyle.random(rng) for s in subjects}
    if spec["kind"] == "vertex":
        v = spec["n_vertices"]
        face = procedural_face_model(v)
        templates = {s: face.subject_template(rng) for s in subjects}
        desc = DatasetDescription(kind="vertex", fps=spec["fps"], units="unknown", source_format="bench", n_vertices=v,
                                  faces=face.faces, topology_id=f"bench_{v}", templates=templates, regions={})
    else:
        names = list(ARKIT_51)[: spec["n_channels"]]
        rig_styles = {s: RigStyle.random(rng) for s in subjects}
        desc = DatasetDescription(kind="rig", fps=spec["fps"], units="unitless", source_format="bench", channel_names=names,
                                  channel_groups={"mouth": names[:10]})
    store = work / "store.zarr"
    lengths = [(f"{i:02d}", seconds) for i, seconds in enumerate(spec["seconds"])]
    lengths += [(f"v{i:02d}", seconds) for i, seconds in enumerate(spec.get("val_seconds", ()))]
    with DatasetWriter(store, name, desc, provenance={"command": "bench_train_throughput"}, resume_key="bench") as writer:
        for i, (sentence, seconds) in enumerate(lengths):
            subject = subjects[i % 2]
            perf = perform(seconds, spec["fps"], rng, styles[subject])
            if spec["kind"] == "vertex":
                frames = face.animate(templates[subject], perf.controls).reshape(perf.n_frames, -1)
            else:
                frames = arkit_weights(perf, rig_styles[subject], names)
            n = len(frames)
            audio = perf.audio[: int(round(n * 16000 / spec["fps"]))].astype(np.float32)
            writer.add(SourceSequence(name=f"{subject}_{sentence}", subject=subject, sentence=sentence, frames=frames,
                                      fps=spec["fps"], source_file=f"bench/{sentence}", source_sha256=f"{i:064x}", audio=audio,
                                      audio_source_rate=16000, labels={},
                                      timestamps=np.arange(n) / spec["fps"] if spec["kind"] == "rig" else None))
    return store


def clip_seconds(pipe) -> float | None:
    return (pipe.split.params or {}).get("clip_seconds")


def write_bench_split(store: Path, dataset: str, pipe, val_clip: float | None) -> tuple[str, str]:
    """Split scheme ``bench-<pipeline>``: the training sequences in ``train``, cut into the clips the
    pipeline's own scheme trains on where it has ``clip_seconds`` (beat-clip: the tail under one clip
    dropped), and the held-out ones (sentence ``v..``) in ``val``, cut into ``val_clip`` clips, the same
    for every side. Returns the scheme and what its training members are."""
    from fdtools.splits.members import format_member
    from fdtools.store import open_store

    ds = open_store(store, mode="r+")[dataset]
    parts: dict[str, list[str]] = {"train": [], "val": []}
    for name in ds.sequences:
        held_out = ds.row(name)["sentence"].startswith("v")
        part, clip = (parts["val"], val_clip) if held_out else (parts["train"], clip_seconds(pipe))
        if clip:
            seq = ds.sequence(name)
            part += [format_member(name, k * clip, (k + 1) * clip) for k in range(seq.n_frames // int(round(clip * seq.fps)))]
        else:
            part.append(name)
    scheme = f"bench-{pipe.name}"
    ds.write_split(scheme, parts, params={}, seed=None)
    clip = clip_seconds(pipe)
    return scheme, f"{len(parts['train'])} {f'{clip:g} s clips' if clip else 'whole sequences'}"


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
    val_clip = clip_seconds(paper_pipe)  # every side scores the same held-out clips
    scheme, members = write_bench_split(store, dataset, paper_pipe, val_clip)
    paper = common + [f"split.scheme={scheme}", f"audio.options={{freeze: {freeze}, spec_augment: false}}"]
    blocks, load = [], load_line(args.max_others)

    # the one-off cost: encoding every sequence of the store with the frozen front end, once
    torch.set_num_threads(args.threads)
    encoder = get_encoder(f"hubert:{hub}", freeze=freeze, spec_augment=False)
    ds = open_store(store, mode="r+")[dataset]
    dataset_audio_s = sum(ds.sequence(n).duration for n in ds.sequences)  # the cache encodes every sequence, held-out ones too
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
        fast_scheme, fast_members = write_bench_split(store, dataset, fast_pipe, val_clip)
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
            # the cache is filled once for all epochs: its cost per second of audio, spread over them
            entry["amortised_audio_s_per_s"] = 1 / (wall.wall_s + cache.wall_s / dataset_audio_s / epochs)
        out["sides"][label] = entry
    ref = out["sides"]["reference-style"]
    for entry in out["sides"].values():
        entry["vs_reference_cpu"] = entry["audio_s_per_cpu_s"] / ref["audio_s_per_cpu_s"]
        entry["vs_reference_wall"] = entry["audio_s_per_s"] / ref["audio_s_per_s"]
        if "amortised_audio_s_per_s" in entry:
            entry["amortised_vs_reference_wall"] = entry["amortised_audio_s_per_s"] / ref["audio_s_per_s"]
    del sides, plan, cached, raw
    gc.collect()
    if args.budget:
        if "fast pipeline" in wanted:
            fresh = {"reference-style": (paper + ["audio.cache=false"], dataset, 1, freeze, members),
                     "fast pipeline": (common + [f"split.scheme={fast_scheme}"], f"{dataset}-fast", fast_pipe.train.batch_size, fast_freeze,
                                       fast_members)}
            out["budget"] = budget_comparison(store, work, fresh, {"fast pipeline": cache.wall_s}, blocks, args)
        else:
            out["budget_skipped"] = "the budget comparison needs the fast pipeline side"
    return out


@torch.no_grad()
def data_space_error(trainer, mean_pose: bool = False) -> float:
    """Mean squared error, in the data's own units, of the clean frames the model predicts on the held-out
    clips at four fixed timesteps with fixed noise per clip: the same frames, timesteps and seeds for
    every side, whatever space (raw, standardised, displacement) its pipeline trains in. ``mean_pose``:
    instead of the model's prediction, its training mean (the model-space origin of a standardising
    pipeline), the error of a face that does not move."""
    from fdtools.train.data import collate

    model = trainer.model
    model.eval()
    n_steps = trainer.scheduler.num_train_timesteps
    timesteps = np.round(np.linspace(0, n_steps - 1, 6)[1:-1]).astype(np.int64)
    total, count = 0.0, 0
    for i in range(len(trainer.val_data)):
        x0, template, batch = trainer._prepare(collate([trainer.val_data[i]]))
        mask = batch["mask"][..., None].to(x0.dtype)
        for ts in timesteps[:1] if mean_pose else timesteps:  # the mean pose does not depend on the timestep
            if mean_pose:
                pred = torch.zeros_like(x0)
            else:
                noise = torch.randn(x0.shape[1:], generator=torch.Generator().manual_seed(i * 131 + int(ts)))[None]
                t = torch.full((1,), int(ts), dtype=torch.long)
                pred = trainer._forward(trainer.scheduler.add_noise(x0, noise, t), t, batch, template, training=False)
            err = (model.to_data_space(pred, batch["template"]) - batch["frames"]) ** 2
            total += float((err * mask).sum())
            count += int(mask.sum()) * err.shape[-1]
    model.train()
    return total / count


def budget_comparison(store: Path, work: Path, fresh: dict, charge: dict[str, float], blocks: list, args) -> dict:
    """Each side trained from its initial weights for ``--budget`` wall seconds on the same data, less
    the one-off work charged to it (the fast pipeline's feature cache), in two halves run A B B A, then
    scored by :func:`data_space_error` on the held-out clips."""
    from fdtools.pipeline import load_pipeline
    from fdtools.train.loop import Trainer

    torch.set_num_threads(args.threads)
    sides, result = {}, {}
    for label, (overrides, pipeline, batch, freeze, members) in fresh.items():
        trainer = Trainer(load_pipeline(pipeline, overrides + ["split.val=val"]), store, work / f"budget-{label.replace(' ', '-')}")
        sides[label] = Side(label, trainer, batch, freeze, members)
        result[label] = {"pipeline": pipeline, "batch": batch, "charged_s": round(charge.get(label, 0.0), 1),
                         "train_s": 0.0, "steps": 0, "audio_s": 0.0, "val_items": len(trainer.val_data),
                         "initial_error": data_space_error(trainer)}
    mean_pose = next((data_space_error(s.trainer, mean_pose=True) for s in sides.values() if s.trainer.model_cfg.normalize == "standardize"), None)
    for order in abba_rounds(list(sides), 2):
        for label in order:
            half = max(0.0, args.budget - charge.get(label, 0.0)) / 2
            entry = result[label]
            with timed_block(f"budget {label}", blocks, limit=args.max_others):
                started = time.perf_counter()
                while time.perf_counter() - started < half:
                    entry["audio_s"] += sides[label].run(1)
                    entry["steps"] += 1
                entry["train_s"] += time.perf_counter() - started
    for label, side in sides.items():
        result[label]["error"] = data_space_error(side.trainer)
        block = summarize(f"budget {label}", blocks)
        result[label]["others"] = block.others_median
    del sides
    gc.collect()
    return {"budget_s": args.budget, "threads": args.threads, "mean_pose_error": mean_pose, "sides": result}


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
    parser.add_argument("--budget", type=float, default=0.0,
                        help="also train reference-style and the fast pipeline from scratch for this many wall seconds each and "
                             "score both on held-out clips (0: off)")
    parser.add_argument("--smoke", action="store_true", help="a small store (fewer vertices, shorter sequences), for a quick check")
    parser.add_argument("--json", type=Path, default=None, help="also write the results, every timed block included, to this file")
    args = parser.parse_args()
    if not (0 <= args.budget <= 86400):
        parser.error("--budget must be between 0 and 86400 seconds")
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
    if "budget" in result:
        budget = result["budget"]
        base = budget["mean_pose_error"]
        print(f"  same wall budget, {budget['budget_s']:g} s per side ({budget['threads']} thread(s), two halves run A B B A; the fast "
              f"pipeline's one-off cache charged to it), trained from scratch, scored on {next(iter(budget['sides'].values()))['val_items']} "
              f"held-out clips: mean squared error of the predicted clean frames in data units at 4 fixed timesteps"
              + (f"; the training mean pose scores {base:.3e}" if base is not None else ""))
        rows = [[label, side["pipeline"], str(side["batch"]), f"{side['train_s']:.0f}", f"{side['charged_s']:g}", str(side["steps"]),
                 f"{side['audio_s']:.0f}", f"{side['initial_error']:.3e}", f"{side['error']:.3e}",
                 f"{side['error'] / base:.3f}" if base else "", "n/a" if side["others"] is None else f"{side['others']:.2f}"]
                for label, side in budget["sides"].items()]
        print(format_table(["side", "pipeline", "batch", "trained s", "charged s", "steps", "audio s", "error at start", "error after",
                            "/ mean pose", "others"], rows, align="lllrrrrrrrr"))
    if "budget_skipped" in result:
        print(f"  {result['budget_skipped']}")
    print("JSON " + json.dumps({k: v for k, v in result.items() if k != "blocks"}, default=vars))


if __name__ == "__main__":
    main()
