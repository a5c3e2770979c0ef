"""``fdtools evaluate RUN --store STORE --out DIR``: the paper's protocols and metrics, with plots."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from fdtools.cli._common import MAX_SAMPLES, SEED_MAX, fail, out_console, print_json, progress


def evaluate_command(
    run: Path = typer.Argument(..., help="Training run directory (best.pt / last.pt), or a bundled model's name (`fdtools models`; a local folder of that name wins)."),
    store: Path = typer.Option(..., "--store", "-s", exists=True, help="Ground-truth store the run was trained on."),
    out: Path = typer.Option(..., "--out", "-o", help="Report folder: metrics.json, metrics.md, per_sequence.csv, PNG plots, prediction stores."),
    split: Optional[str] = typer.Option(None, "--split", help="Split name in the run's scheme (default: test_a / test_b when the scheme has them, else the run's test split)."),
    protocol: str = typer.Option("test-a", "--protocol", help="test-a: seen subjects under their own condition; test-b: unseen subjects under every training condition, averaged."),
    pred: Optional[Path] = typer.Option(None, "--pred", exists=True, help="Score this prediction store (written by `fdtools sample`) instead of sampling."),
    num_samples: int = typer.Option(1, "--num-samples", "-k", min=1, max=MAX_SAMPLES, help="Samples (seeds) per sequence and condition; K > 1 adds sample diversity."),
    sampler: Optional[str] = typer.Option(None, "--sampler", help="ddpm or ddim (default: the run's pipeline sample.scheduler)."),
    steps: Optional[int] = typer.Option(None, "--steps", min=1, max=10_000, help="Reverse diffusion steps (default: the pipeline's sample.steps)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, max=SEED_MAX, help="Seed of sample 0; sample k uses seed + k, or seed + c*K + k under the c-th condition with sample.condition_noise: per_condition (default: the pipeline's)."),
    checkpoint: Optional[str] = typer.Option(None, "--checkpoint", help="best or last (default: the pipeline's choice, best)."),
    compare: Optional[list[Path]] = typer.Option(None, "--compare", help="Another run to sample and score the same way (repeatable); one table row each."),
    regions: str = typer.Option("default", "--regions", help="Region set for lip/upper-face metrics: default (fdtools' regions and name-based channel groups) or reference (FaceDiffuser's masks, comparable with the paper)."),
    controls: bool = typer.Option(True, "--controls/--no-controls", help="Also score the run driven by mismatched audio (another test member's, length-matched)."),
    dataset: Optional[str] = typer.Option(None, "--dataset", "-d", help="Dataset in the store (default: the run's)."),
    head: Optional[str] = typer.Option(None, "--head", help="Joint runs: score this head only (default: every head, each on its own dataset and protocol, into OUT/<head>/)."),
    rig_fdd: Optional[str] = typer.Option(None, "--rig-fdd", help="Rig FDD formula: summed (the reference's: std over time of the sum over upper-face channels of x^2) or channel_mean (fdtools: mean over channels of each channel's std of x^2); default the pipeline's evaluate.rig_fdd."),
    json_out: bool = typer.Option(False, "--json", help="Print metrics.json to stdout."),
) -> None:
    """Sample a run's test split (or score --pred), write the paper's metrics, baselines and plots."""
    from fdtools.errors import FdtoolsError
    from fdtools.evaluate.protocol import PROTOCOLS
    from fdtools.evaluate.regions import REGION_SETS
    from fdtools.evaluate.run import evaluate_heads, evaluate_run
    from fdtools.metrics.rig import RIG_FDD_FORMULAS
    from fdtools.sample.run import run_heads

    if protocol not in PROTOCOLS:
        raise typer.BadParameter(f"choose from {', '.join(PROTOCOLS)}", param_hint="--protocol")
    if regions not in REGION_SETS:
        raise typer.BadParameter(f"choose from {', '.join(REGION_SETS)}", param_hint="--regions")
    if rig_fdd not in (None, *RIG_FDD_FORMULAS):
        raise typer.BadParameter(f"choose from {', '.join(RIG_FDD_FORMULAS)}", param_hint="--rig-fdd")
    if checkpoint not in (None, "best", "last"):
        raise typer.BadParameter("choose best or last", param_hint="--checkpoint")
    with progress(transient=True) as bar:
        def factory(description: str, total: int):
            task = bar.add_task(description, total=total)
            return lambda: bar.advance(task)

        try:
            options = dict(split=split, protocol=protocol, num_samples=num_samples, sampler=sampler, steps=steps, seed=seed,
                           checkpoint=checkpoint, regions=regions, controls=controls, rig_fdd=rig_fdd, progress=factory)
            if head is None and run_heads(run, checkpoint):  # a joint run: every head on its own protocol
                document = evaluate_heads(run, store, out=out, pred=pred, compare=list(compare or []), dataset=dataset, **options)
            else:
                document = evaluate_run(run, store, out=out, pred=pred, compare=list(compare or []), dataset=dataset, head=head, **options)
        except FdtoolsError as err:
            fail(str(err))
    if json_out:
        print_json({k: v for k, v in document.items() if k not in ("table", "documents")})
        return
    out_console.print(document["table"], highlight=False, markup=False)
    out_console.print("wrote " + ", ".join([*document["files"].values(), *document.get("plots", {}).values()]), highlight=False)


def register(app: typer.Typer) -> None:
    app.command("evaluate", no_args_is_help=True)(evaluate_command)
