"""``fdtools sample RUN --audio PATH --out OUT``: animation for a wav (or a folder of them) into a store."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from fdtools.cli._common import MAX_SAMPLES, SEED_MAX, err_console, out_console, print_json, progress


def sample_command(
    run_dir: Path = typer.Argument(..., help="Training run folder (holds best.pt / last.pt), or a bundled model's name such as facegood-starter (`fdtools models`; a local folder of that name wins)."),
    audio: Path = typer.Option(..., "--audio", "-a", help="An audio file (wav/flac/ogg/mp3, any rate and channels) or a folder of them."),
    out: Path = typer.Option(..., "--out", "-o", help="Animation store to write (an fdtools store: info, validate, export read it)."),
    subject: Optional[list[str]] = typer.Option(None, "--subject", "-s", help="Training subject to condition on (repeatable; default: the run's)."),
    all_subjects: bool = typer.Option(False, "--all-subjects", help="Condition on every training subject in turn (the paper's Test-B)."),
    template: Optional[Path] = typer.Option(None, "--template", help="OBJ/PLY neutral face to animate (vertex runs; default: the condition's)."),
    num_samples: int = typer.Option(1, "--num-samples", "-k", min=1, max=MAX_SAMPLES, help="Different samples of each audio and condition."),
    sampler: Optional[str] = typer.Option(None, "--sampler", help="ddpm (ancestral; all steps = the reference), ddim or dpmpp (DPM-Solver++; default: the pipeline's)."),
    steps: Optional[int] = typer.Option(None, "--steps", min=1, max=10_000, help="Denoising steps (default: the pipeline's; ddpm with fewer steps is respaced)."),
    eta: Optional[float] = typer.Option(None, "--eta", min=0.0, max=1.0, help="DDIM noise (0 = deterministic)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, max=SEED_MAX, help="Base seed; sample k uses seed + k (seed + c*K + k under the c-th condition with sample.condition_noise: per_condition)."),
    head: Optional[str] = typer.Option(None, "--head", "--dataset", help="Joint runs: the head (dataset) to animate; its output goes to that dataset in OUT."),
    all_heads: bool = typer.Option(False, "--all-heads", help="Joint runs: animate every head; each head's output goes to its own dataset in OUT."),
    checkpoint: Optional[str] = typer.Option(None, "--checkpoint", help="best, last or a .pt file (default: the pipeline's sample.checkpoint)."),
    device: str = typer.Option("cpu", "--device", help="cpu or cuda."),
    precision: Optional[str] = typer.Option(None, "--precision", help="fp32, bf16 (autocast matrix products) or auto (bf16 only where measured faster on this machine); default: the pipeline's sample.precision."),
    dataset: Optional[str] = typer.Option(None, "--dataset-name", help="Dataset name in OUT (default: the run's dataset)."),
    window: Optional[float] = typer.Option(None, "--window-seconds", min=0.5, max=600.0, help="Audio per denoising window for long clips (results do not depend on it)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace the dataset if OUT already holds it."),
    append: bool = typer.Option(False, "--append", help="Add the new sequences to the dataset OUT already holds."),
    blinks: bool = typer.Option(False, "--blinks/--no-blinks", help="Rig runs with ARKit names: add seeded blinks and eye darts where the model leaves the eyes still."),
    yes: bool = typer.Option(False, "--yes", "-y", help="Start a job estimated to take over 30 minutes or write over 8 GiB (refused without it)."),
    json_out: bool = typer.Option(False, "--json", help="Print what was written (and the estimate) as JSON."),
) -> None:
    """Turn speech into animation with a trained run; writes one sequence per (audio, condition, sample)."""
    from fdtools.errors import ConfigError
    from fdtools.cli._logging import quiet
    from fdtools.sample.estimate import confirm_or_refuse, estimate_sampling
    from fdtools.sample.run import load_run, run_heads
    from fdtools.sample.sources import ClipSource, find_audio_files, load_template
    from fdtools.sample.to_store import sample_heads_to_store

    if subject and all_subjects:
        raise ConfigError("choose --subject or --all-subjects, not both")
    files = find_audio_files(audio)
    tmpl = load_template(template) if template is not None else None
    if head and all_heads:
        raise ConfigError("choose --head or --all-heads, not both")
    heads: list[str] = []
    if all_heads:
        heads = run_heads(run_dir, checkpoint)
        if not heads:
            raise ConfigError(f"{run_dir}: --all-heads needs a joint run; this run has one dataset")
        if dataset:
            raise ConfigError("--dataset-name names one output dataset; with --all-heads each head writes its own dataset")
        if tmpl is not None:
            raise ConfigError("--template applies to one vertex head; use --head NAME with it")
        if subject:
            raise ConfigError("--subject names one head's subject; use --head NAME with it, or --all-subjects")
    first = load_run(run_dir, checkpoint, device=device, head=heads[0] if all_heads else head)
    runs = [first.with_head(name) for name in heads] if all_heads else [first]
    upper_faces = None
    if blinks:
        from fdtools.rigs.blinks import UpperFace
        from fdtools.sample.engine import SamplerSettings

        upper_faces = [UpperFace.for_channels(r.channel_names if r.kind == "rig" else None, r.fps,
                                              SamplerSettings.resolve(r, sampler, steps, eta, seed).seed, f"{r.run_dir} ({r.kind} run)")
                       for r in runs]
    conditions = "all" if all_subjects else (list(subject) if subject else None)
    estimate = estimate_sampling(runs, files, conditions=conditions, num_samples=num_samples, sampler=sampler, steps=steps, eta=eta,
                                 seed=seed, window_seconds=window)
    if not json_out and not quiet():
        err_console.print(estimate.describe(), highlight=False, soft_wrap=True)
    confirm_or_refuse(estimate, yes)
    with progress(transient=True) as bar:
        label = f" ({', '.join(r.head for r in runs)})" if first.head else ""
        task = bar.add_task(f"sampling {len(files)} clip(s){label}", total=len(files))
        reports = sample_heads_to_store(
            runs, (ClipSource.from_file(f) for f in files), out, conditions=conditions, num_samples=num_samples, sampler=sampler,
            steps=steps, eta=eta, seed=seed, template=tmpl, template_name=template.stem if template else "template",
            overwrite=overwrite, append=append, datasets=[dataset] if dataset else None, window_seconds=window, precision=precision,
            on_clip=lambda _: bar.advance(task), upper_faces=upper_faces)
    summaries = [report.as_dict() for report in reports]
    for summary, face in zip(summaries, upper_faces or []):
        summary["upper_face"] = face.report  # per sequence: blinks and darts written, eye channels left to the model
    if json_out:
        document = {"heads": {r.head: s for r, s in zip(runs, summaries)}} if all_heads else summaries[0]
        print_json({**document, "estimate": estimate.as_dict()})
        return
    for summary in summaries:
        s = summary["settings"]
        out_console.print(f"sampled {summary['n_sequences']} sequence(s) from {len(files)} clip(s) ({summary['audio_seconds']:.1f} s of audio) "
                          f"with {s['sampler']} {s['steps']} steps in {summary['compute_seconds']:.1f} s "
                          f"({summary['seconds_per_audio_second']:.3f} s per audio second) -> {out} (dataset {summary['dataset']})", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("sample", no_args_is_help=True)(sample_command)
