"""Sampling speed and memory at the paper's sizes: reference-style loop vs fdtools' default sampler.

Both sides load the *same checkpoint file* (written here, with Adam state as a trained run has) in
a fresh process each, and sample the same audio:

* **reference-style**: ancestral DDPM over all T training steps, the speech encoder re-run on the
  raw waveform inside every step, batch 1 (what the FaceDiffuser reference does). Its cost per step
  is constant, so it is timed over ``--reference-steps`` steps and multiplied by T (printed as such).
* **fdtools default**: ``Run.sample`` with the given sampler (default DDIM, 20 steps), the encoder
  run once per window of audio.

Sizes (``--which``): ``biwi`` = 23370 vertices, feature/GRU 512/512, T = 500 (pipelines/biwi.yaml);
``beat`` = 51 ARKit channels, 256/256, T = 1000 (pipelines/beat.yaml). The audio encoder is a
HuBERT-base architecture with random weights saved locally (no weights can be downloaded), loaded
as ``hubert:<dir>`` with the paper's freeze setting. Prints compute seconds per second of audio,
the ratio, and peak RSS of each process next to the size of the weights sampling needs, in total and
above the interpreter (torch, fdtools and transformers imported, nothing loaded).

Usage: ``python benchmarks/bench_sample.py [--which biwi,beat] [--seconds 4,60] [--sides reference,ours] [--reference-steps 3]
[--sampler ddim --steps 20] [--precision fp32|bf16] [--threads 2]``.

Samplers: ``--sweep ddim:20,ddim:10,dpmpp:5`` instead times those fdtools settings on one loaded model,
interleaved ABBA in one process (fresh processes of one machine can differ by tens of per cent), and
prints each one's cost per second of audio and relative to the first setting.

Long audio: ``--long-run RUN [--long 60,600]`` instead samples synthetic speech-like audio of each
length with run RUN (e.g. ``demo/runs/biwi-demo``) into an animation store (``fdtools sample``'s
code path), in a fresh process each, and prints peak RSS per length: memory must not grow with it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SIZES = {
    "biwi": {"pipeline": "biwi", "kind": "vertex", "channels": 3 * 23370, "subjects": 6, "fps": 25.0},
    "beat": {"pipeline": "beat", "kind": "rig", "channels": 51, "subjects": 1, "fps": 30.0},
}
HUBERT_BASE = dict(hidden_size=768, num_hidden_layers=12, num_attention_heads=12, intermediate_size=3072)


def write_checkpoint(work: Path, which: str, hubert: Path) -> Path:
    """A run directory with a paper-size checkpoint (random weights, Adam state included)."""
    import numpy as np
    import torch
    from dataclasses import replace

    from fdtools.audio.encoders import get_encoder
    from fdtools.model.facediffuser import FaceDiffuser
    from fdtools.pipeline import load_pipeline
    from fdtools.train import checkpoint as ckpt_io
    from fdtools.diffusion import DDPMScheduler

    size = SIZES[which]
    pipe = load_pipeline(size["pipeline"], [f"audio.encoder=hubert:{hubert}"])
    encoder = get_encoder(pipe.audio.encoder, **pipe.audio.options)
    cfg = replace(pipe.model, kind=size["kind"], n_channels=size["channels"], n_subjects=size["subjects"], audio_dim=encoder.dim,
                  audio_frames_per_frame=2, diffusion_steps=int(pipe.diffusion["num_train_timesteps"]))
    torch.manual_seed(0)
    model = FaceDiffuser(cfg, encoder)
    params = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.Adam(params, lr=1e-4)
    for p in params:
        p.grad = torch.zeros_like(p)
    optimizer.step()  # allocates exp_avg / exp_avg_sq, as in a trained run's checkpoint
    subjects = [f"S{i}" for i in range(size["subjects"])]
    rng = np.random.default_rng(0)
    templates = {s: torch.from_numpy(rng.normal(0, 0.1, size["channels"]).astype(np.float32)) for s in subjects} if size["kind"] == "vertex" else {}
    data = {"store_path": "", "store_fingerprint": "", "dataset": which, "dataset_fingerprint": "", "kind": size["kind"], "native_fps": size["fps"],
            "fps": size["fps"], "frame_stride": 1, "units": "m" if size["kind"] == "vertex" else "unitless", "normalization_recipe": {"recipe": "none"},
            "channel_names": None if size["kind"] == "vertex" else [f"c{i}" for i in range(size["channels"])], "channel_groups": {},
            "topology_id": None, "n_vertices": size["channels"] // 3 if size["kind"] == "vertex" else None, "n_channels": size["channels"],
            "train_subjects": subjects, "unseen_subject": subjects[0], "templates": templates, "regions": {}, "faces": None,
            "split": {}, "feature_key": None}
    payload = {"format": ckpt_io.CHECKPOINT_FORMAT, "version": ckpt_io.CHECKPOINT_VERSION, "epoch": 0, "global_step": 1,
               "best": {"metric": "val_loss", "value": 0.0, "epoch": 0}, "pipeline": pipe.to_dict(), "model_config": cfg.to_dict(),
               "scheduler": DDPMScheduler.from_config(pipe.diffusion).config,
               "encoder": {"spec": pipe.audio.encoder, "options": dict(pipe.audio.options), "signature": encoder.signature()},
               "data": data, "model": model.checkpoint_state(), "optimizer": optimizer.state_dict(), "rng": {}}
    run = work / f"run-{which}"
    ckpt_io.atomic_torch_save(payload, run / ckpt_io.LAST)
    return run


def peak_rss_bytes() -> int:
    """This process's peak resident set (VmHWM; ru_maxrss would carry the parent's over exec)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def weights_bytes(run) -> int:
    """What the loaded model's parameters and buffers occupy (the yardstick of sampling memory)."""
    return sum(t.numel() * t.element_size() for t in list(run.model.parameters()) + list(run.model.buffers()))


def child(args: argparse.Namespace) -> None:
    """One side's measurement in this (fresh) process; prints a JSON line with its timed blocks.

    After a warm-up, ``--repeats`` blocks run with one torch thread (their CPU seconds are the
    figure that survives a shared machine) and ``--repeats`` with ``--threads`` (their wall time).
    """
    import numpy as np
    import torch

    torch.set_num_threads(args.threads)
    from fdtools.sample import load_run

    import fdtools.model.facediffuser  # noqa: F401  (the interpreter with torch and fdtools loaded)
    try:  # and the speech encoder's library: its code (about 150 MiB resident) is not the model's memory
        import transformers.models.hubert.modeling_hubert  # noqa: F401
    except ImportError:
        pass
    from _timing import timed_block

    base_rss = peak_rss_bytes()
    rng = np.random.default_rng(0)
    audio = 0.1 * rng.standard_normal(int(args.seconds * 16000), dtype=np.float32)
    if args.side == "store":
        from fdtools.sample import ClipSource, sample_to_store

        t = np.arange(audio.size, dtype=np.float32) / np.float32(16000)  # float32 throughout: RSS is what sampling adds
        audio += np.float32(0.3) * np.sin(np.float32(2 * np.pi * 180) * t) * (np.sin(np.float32(2 * np.pi * 2.5) * t) > 0)
        del t
        run = load_run(args.run)
        loaded = peak_rss_bytes()
        weights = weights_bytes(run)
        started = time.perf_counter()
        with tempfile.TemporaryDirectory() as out:
            sample_to_store(run, [ClipSource("long", audio)], Path(out) / "anim.zarr", sampler=args.sampler, steps=args.steps)
        elapsed = time.perf_counter() - started
        print("RESULT " + json.dumps({"side": "store", "seconds": args.seconds, "compute_seconds": elapsed, "baseline_rss": base_rss,
                                      "loaded_rss": loaded, "peak_rss": peak_rss_bytes(), "weights_bytes": weights}))
        return
    run = load_run(args.run, "last")
    if args.side == "sweep":
        sampler_sweep(args, run, audio, base_rss)
        return
    weights = weights_bytes(run)
    result = {"side": args.side, "seconds": args.seconds, "weights_bytes": weights, "baseline_rss": base_rss}
    if args.side in ("ours", "ours-full"):
        chain = "full" if args.side == "ours-full" else "auto"
        from fdtools.sample.engine import _latent_map
        from fdtools.model.layers import noise_input_linear

        if chain == "auto" and noise_input_linear(run.model.noise_encoder) is not None:
            started = time.perf_counter()
            _latent_map(run.model)  # one-off per loaded model: W_n W_o
            result["latent_map_seconds"] = time.perf_counter() - started
        run.sample(audio[:16000 * 2], sampler=args.sampler, steps=2, precision=args.precision, chain=chain)  # warm-up

        def once() -> None:
            run.sample(audio, sampler=args.sampler, steps=args.steps, precision=args.precision, chain=chain)

        result["settings"] = f"{args.sampler}{args.steps}, encoder once per window, chain {chain}, precision {args.precision}, batch 1"
        scale, n_timed = 1.0, None
    else:
        from fdtools.diffusion import make_scheduler
        from fdtools.sample.engine import AUDIO_PAD

        model = run.model
        sched = make_scheduler("ddpm", run.checkpoint["scheduler"])
        sched.set_timesteps(None)
        t_total = len(sched.timesteps)
        n = int(args.seconds * run.fps)
        wave = torch.from_numpy(np.pad(audio, (0, AUDIO_PAD)))[None]
        x0_init = torch.randn(1, n, run.n_channels)
        subject = torch.tensor([0])
        template = torch.from_numpy(run.templates["S0"].reshape(1, -1)) if run.kind == "vertex" else None
        model_tmpl = model.model_template(template, 1, torch.device("cpu")) if template is not None else None
        timesteps = sched.timesteps.tolist()

        def steps(ts) -> None:
            x = x0_init
            with torch.no_grad():
                for t in ts:
                    cond = model.encode_audio(wave, [n], run.fps)  # re-run every step, as the reference does
                    x0 = model(x, torch.tensor([t]), cond, subject if model.style is not None else None, model_tmpl)
                    x = sched.step(x0, t, x).prev_sample

        steps(timesteps[:1])  # warm-up

        def once() -> None:
            steps(timesteps[1:args.reference_steps + 1])

        scale, n_timed = t_total / args.reference_steps, args.reference_steps
        result["settings"] = (f"ancestral DDPM x {t_total} steps (timed over {args.reference_steps}, x {t_total}), encoder on the raw "
                              f"waveform every step, batch 1, fp32")
    blocks = []
    for threads in (1, args.threads):
        torch.set_num_threads(threads)
        for _ in range(args.repeats):
            with timed_block(f"{args.side}@{threads}", blocks, limit=args.max_others):
                once()
    for b in blocks:  # per block: seconds for the whole clip (the reference's all-steps extrapolation)
        b.wall_s *= scale
        b.cpu_s *= scale
    result.update(blocks=[vars(b) for b in blocks], extrapolation=scale, timed_steps=n_timed, peak_rss=peak_rss_bytes())
    if args.profile:  # where the time goes: torch's operator table, by input shape, one thread (after the peak
        # RSS is taken: the profiler's own records would count as sampling memory)
        from torch.profiler import ProfilerActivity, profile

        torch.set_num_threads(1)
        with profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
            once()
        table = prof.key_averages(group_by_input_shape=True).table(sort_by="self_cpu_time_total", row_limit=14, max_name_column_width=28,
                                                                   max_shapes_column_width=70)
        result["profile"] = table
    print("RESULT " + json.dumps(result))


def parse_sweep(text: str) -> list[tuple[str, int]]:
    """``ddim:20,ddim:10,dpmpp:5`` -> [(sampler, steps), ...]."""
    settings = []
    for item in text.split(","):
        name, _, steps = item.partition(":")
        if not steps.isdigit() or int(steps) < 1:
            raise SystemExit(f"--sweep: expected SAMPLER:STEPS items such as ddim:10, got {item!r}")
        settings.append((name, int(steps)))
    return settings


def sampler_sweep(args: argparse.Namespace, run, audio, base_rss: int) -> None:
    """Every sampler setting on the same loaded model, interleaved ABBA in this one process.

    Per setting and thread count (1, then ``--threads``), ``--repeats`` rounds; fresh processes of one
    machine can differ by tens of per cent in speed, so settings are compared only within a process.
    """
    import torch

    from _timing import abba_rounds, timed_block
    from fdtools.model.layers import noise_input_linear
    from fdtools.sample.engine import _latent_map

    settings = {f"{name}{steps}": (name, steps) for name, steps in parse_sweep(args.sweep)}
    labels = list(settings)
    if noise_input_linear(run.model.noise_encoder) is not None:
        _latent_map(run.model)  # the one-off W_n W_o, outside every block
    run.sample(audio[:16000 * 2], sampler=settings[labels[0]][0], steps=2, precision=args.precision)  # warm-up
    blocks = []
    for threads in (1, args.threads):
        torch.set_num_threads(threads)
        for order in abba_rounds(labels, args.repeats):
            for label in order:
                name, steps = settings[label]
                with timed_block(f"{label}@{threads}", blocks, limit=args.max_others):
                    run.sample(audio, sampler=name, steps=steps, precision=args.precision)
    print("RESULT " + json.dumps({"side": "sweep", "labels": labels, "blocks": [vars(b) for b in blocks],
                                  "baseline_rss": base_rss, "peak_rss": peak_rss_bytes()}))


def print_sweep(args: argparse.Namespace, run: Path, which: str, seconds: float) -> None:
    from _timing import Block, format_table, summarize

    r = measure(args, run, "sweep", seconds)
    blocks = [Block.from_dict(b) for b in r["blocks"]]
    rows, first = [], None
    for label in r["labels"]:
        cpu, wall = summarize(f"{label}@1", blocks), summarize(f"{label}@{args.threads}", blocks)
        first = first or (cpu, wall)
        rows.append([label, f"{cpu.cpu_s / seconds:.4f}", f"{wall.wall_s / seconds:.4f}", f"{cpu.cpu_s / first[0].cpu_s:.2f}",
                     f"{wall.wall_s / first[1].wall_s:.2f}", cpu.note(), wall.note()])
    print(f"{which}, {seconds:g} s audio, one process, settings interleaved ABBA ({args.precision}, chain auto, batch 1):")
    print(format_table(["setting", "CPU s/s (1 thread)", f"wall s/s ({args.threads} threads)", "CPU vs first", "wall vs first",
                        "CPU blocks", "wall blocks"], rows))


def streaming_latency(args: argparse.Namespace) -> None:
    """Feed 20 s of audio in 20 ms chunks; latency = algorithmic (window + look-ahead) + compute per window."""
    import numpy as np
    import torch

    from fdtools.sample import load_run

    torch.set_num_threads(args.threads)
    run = load_run(args.long_run)
    audio = (0.1 * np.random.default_rng(0).standard_normal(20 * 16000)).astype(np.float32)
    for window, context in ((1.0, 0.5), (0.5, 0.25)):
        stream = run.stream(sampler=args.sampler, steps=args.steps, window_seconds=window, context_seconds=context)
        computes = []
        for i in range(0, audio.size, 320):
            if len(stream.feed(audio[i:i + 320])):
                computes.append(stream.last_window_seconds)
        stream.finish()
        worst = max(computes)
        print(f"  streaming, window {window} s + look-ahead {context} s: algorithmic latency {stream.latency_seconds:.2f} s, "
              f"compute per window median {np.median(computes):.3f} s / max {worst:.3f} s -> end-to-end <= {stream.latency_seconds + worst:.2f} s"
              f" ({'keeps up' if worst < window else 'falls behind'} with real time)")


def measure(args: argparse.Namespace, run: Path, side: str, seconds: float) -> dict:
    cmd = [sys.executable, __file__, "--child", "--run", str(run), "--side", side, "--seconds", str(seconds), "--threads", str(args.threads),
           "--sampler", args.sampler, "--steps", str(args.steps), "--reference-steps", str(args.reference_steps), "--precision", args.precision,
           "--repeats", str(args.repeats), "--max-others", str(args.max_others)] + (["--profile"] if args.profile else []) + \
        (["--sweep", args.sweep] if args.sweep else [])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "benchmarks")])}
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    line = next((ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")), None)
    if line is None:
        raise SystemExit(f"{side} failed:\n{proc.stderr[-3000:]}")
    return json.loads(line[len("RESULT "):])


def compare(args: argparse.Namespace, run: Path, which: str, seconds: float, sides: list[str]) -> dict:
    """Every side in fresh processes, in ABBA order over ``--rounds`` rounds; per side the medians of its clean blocks."""
    from _timing import Block, abba, summarize

    results: dict[str, list[dict]] = {s: [] for s in sides}
    for side in abba(sides, args.rounds):
        results[side].append(measure(args, run, side, seconds))
    out = {}
    for side, runs in results.items():
        blocks = [Block.from_dict(b) for r in runs for b in r["blocks"]]
        first = runs[0]
        out[side] = {"settings": first["settings"], "weights_bytes": first["weights_bytes"], "baseline_rss": first["baseline_rss"],
                     "peak_rss": max(r["peak_rss"] for r in runs), "latent_map_seconds": first.get("latent_map_seconds"),
                     "cpu": summarize(f"{side}@1", blocks), "wall": summarize(f"{side}@{args.threads}", blocks),
                     "profile": first.get("profile")}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--which", default="biwi,beat")
    parser.add_argument("--seconds", default="4,60")
    parser.add_argument("--reference-steps", type=int, default=3)
    parser.add_argument("--sampler", default="ddim")
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--precision", default="fp32", choices=["fp32", "bf16", "auto"])
    parser.add_argument("--threads", type=int, default=2, help="torch threads of the wall-time blocks (CPU-second blocks use 1)")
    parser.add_argument("--rounds", type=int, default=2, help="ABBA rounds: each side runs once per round, in a fresh process")
    parser.add_argument("--repeats", type=int, default=2, help="timed blocks per side, process and thread setting")
    parser.add_argument("--max-others", type=float, default=0.25, help="flag blocks where other processes used more of the machine")
    parser.add_argument("--profile", action="store_true", help="print each side's top operators (torch.profiler, 1 thread, one extra run)")
    parser.add_argument("--sides", default="reference,ours", help="comma list of reference, ours (ours alone: memory and speed without the slow reference)")
    parser.add_argument("--full-chain", action="store_true", help="also time fdtools with the full-width chain (chain=full)")
    parser.add_argument("--sweep", help="SAMPLER:STEPS,... (e.g. ddim:20,ddim:10,dpmpp:5): time these fdtools settings on one loaded model, "
                        "interleaved in one process, instead of the sides")
    parser.add_argument("--long-run", type=Path, help="a run folder: measure long-audio sampling into a store instead")
    parser.add_argument("--long", default="60,600", help="audio lengths in seconds for --long-run")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--run", help=argparse.SUPPRESS)
    parser.add_argument("--side", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        args.seconds = float(args.seconds)
        child(args)
        return
    if args.long_run is not None:
        print(f"threads {args.threads}; run {args.long_run}; {args.sampler} {args.steps} steps into an animation store")
        for seconds in [float(s) for s in args.long.split(",")]:
            r = measure(args, args.long_run, "store", seconds)
            print(f"  {seconds:6.0f} s audio: {r['compute_seconds']:7.1f} s compute ({r['compute_seconds'] / seconds:.3f} s/s), "
                  f"peak RSS {r['peak_rss'] / 2**20:.0f} MiB (run loaded: {r['loaded_rss'] / 2**20:.0f} MiB; "
                  f"{(r['peak_rss'] - r['baseline_rss']) / r['weights_bytes']:.2f}x the {r['weights_bytes'] / 2**20:.0f} MiB of weights "
                  f"above the {r['baseline_rss'] / 2**20:.0f} MiB interpreter)")
        streaming_latency(args)
        return
    import transformers

    from _timing import load_line

    if args.sweep:
        parse_sweep(args.sweep)  # a typo fails before the checkpoint is written
    sides = [side for side in args.sides.split(",") if side] + (["ours-full"] if args.full_chain else [])
    if not sides or set(sides) - {"reference", "ours", "ours-full"}:
        raise SystemExit(f"--sides: choose from reference, ours (got {args.sides!r})")
    with tempfile.TemporaryDirectory(prefix="fdtools-bench-sample-") as tmp:
        work = Path(tmp)
        hubert = work / "hubert-base-random"
        transformers.HubertModel(transformers.HubertConfig(**HUBERT_BASE)).save_pretrained(hubert)
        what = (f"sampler settings {args.sweep} in one process, {args.repeats} ABBA round(s) per thread setting" if args.sweep else
                f"fdtools side: {args.sampler} {args.steps} steps, precision {args.precision}; sides {', '.join(sides)} in fresh processes, "
                f"ABBA over {args.rounds} round(s), {args.repeats} block(s) per side and thread setting")
        print(f"HuBERT-base architecture, random weights; {what}: CPU seconds with 1 torch thread, wall with {args.threads}; "
              f"{load_line(args.max_others)}")
        for which in args.which.split(","):
            run = write_checkpoint(work, which, hubert)
            size_mb = (run / "last.pt").stat().st_size / 2**20
            for seconds in [float(s) for s in args.seconds.split(",")]:
                if args.sweep:
                    print_sweep(args, run, which, seconds)
                    continue
                res = compare(args, run, which, seconds, sides)
                ref = res.get("reference")
                w = next(iter(res.values()))["weights_bytes"]
                print(f"{which} ({SIZES[which]['channels']} channels), {seconds:g} s audio, checkpoint {size_mb:.0f} MiB, weights {w / 2**20:.0f} MiB")
                for side, r in res.items():
                    one_off = f"; one-off W_n W_o {r['latent_map_seconds']:.2f} s per loaded model" if r.get("latent_map_seconds") else ""
                    print(f"  {side:10s} CPU {r['cpu'].cpu_s / seconds:8.4f} s per audio s with 1 thread ({r['cpu'].note()}) | "
                          f"wall {r['wall'].wall_s / seconds:8.4f} s per audio s with {args.threads} threads ({r['wall'].note()})")
                    print(f"             [{r['settings']}{one_off}] peak RSS {r['peak_rss'] / 2**20:.0f} MiB = {r['peak_rss'] / w:.2f}x weights "
                          f"({(r['peak_rss'] - r['baseline_rss']) / w:.2f}x above the {r['baseline_rss'] / 2**20:.0f} MiB interpreter)")
                for side, r in res.items():
                    if r.get("profile"):
                        print(f"  profile of {side} (self CPU time, one thread):\n{r['profile']}")
                for side in ([] if ref is None else [other for other in sides if other != "reference"]):
                    print(f"  speed-up {side} vs reference: {ref['cpu'].cpu_s / res[side]['cpu'].cpu_s:.0f}x in CPU seconds (1 thread), "
                          f"{ref['wall'].wall_s / res[side]['wall'].wall_s:.0f}x in wall time ({args.threads} threads)")
                print("JSON " + json.dumps({"which": which, "seconds": seconds, **{k: {**v, "cpu": vars(v["cpu"]), "wall": vars(v["wall"])}
                                                                                 for k, v in res.items()}}))


if __name__ == "__main__":
    main()
