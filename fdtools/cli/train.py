"""``fdtools train STORE --pipeline FILE --out RUN [section.key=value ...]``: train FaceDiffuser.

Multi-GPU / multi-node: launch the same command under torchrun,
``torchrun --nproc_per_node N $(which fdtools) train STORE --pipeline FILE --out RUN`` (add torchrun's
``--nnodes/--node_rank/--rdzv_endpoint`` for several nodes). Every rank trains on its share of the
epoch, gradients are averaged by DDP, and rank 0 writes the run directory.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from fdtools.cli._common import err_console, out_console, print_json, progress


def train_command(
    store: str = typer.Argument(..., help="Store written by `fdtools ingest` (a folder, or an fsspec URL with cached features)."),
    pipeline: str = typer.Option(..., "--pipeline", "-p", help="Pipeline YAML file, or a bundled pipeline name (e.g. beat-demo)."),
    out: Path = typer.Option(..., "--out", "-o", help="Run directory (checkpoints, metrics.jsonl)."),
    overrides: Optional[list[str]] = typer.Argument(None, help="Pipeline overrides, e.g. model.gru_dim=128 train.epochs=3."),
    dataset: Optional[str] = typer.Option(None, "--dataset", "-d", help="Dataset in the store (default: the pipeline's, or the only one)."),
    resume: bool = typer.Option(False, "--resume", help="Continue an interrupted run from RUN/last.pt."),
    json_out: bool = typer.Option(False, "--json", help="Print the run summary as JSON."),
) -> None:
    """Train a FaceDiffuser model on a stored split; keeps RUN/best.pt and RUN/last.pt."""
    from fdtools.pipeline import load_pipeline
    from fdtools.train.loop import train

    config = load_pipeline(pipeline, list(overrides or []))
    if resume and not (out / "last.pt").is_file():
        raise typer.BadParameter(f"{out}: nothing to resume (no last.pt)", param_hint="--resume")
    if not resume and (out / "last.pt").is_file():
        raise typer.BadParameter(f"{out} already holds a run; pass --resume to continue it or choose another --out", param_hint="--out")
    import os

    is_main = int(os.environ.get("RANK", "0")) == 0
    with progress(transient=False) as bar:
        tasks: dict[str, int] = {}

        def report(event: str, data: dict) -> None:
            if not is_main:
                return
            if event == "feature":
                if "features" not in tasks:
                    tasks["features"] = bar.add_task("caching audio features", total=None)
                bar.advance(tasks["features"])
            elif event == "epoch_start":
                if "epochs" not in tasks:
                    tasks["epochs"] = bar.add_task("epochs", total=data["epochs"], completed=data["epoch"])
                tasks["batches"] = bar.add_task(f"epoch {data['epoch'] + 1}", total=data["batches"])
            elif event == "step":
                bar.update(tasks["batches"], advance=1, description=f"epoch {data['epoch'] + 1} loss {data['loss']:.4f}")
            elif event == "epoch_end":
                bar.remove_task(tasks.pop("batches"))
                bar.advance(tasks["epochs"])
                val = data["val_loss"]
                bar.console.print(f"epoch {data['epoch'] + 1}: train {data['train_loss']:.5f}"
                                  + (f"  val {val:.5f}" if val is not None else "") + ("  (best)" if data["best"] else ""), highlight=False)
            elif event == "warning":
                err_console.print(f"[yellow]warning:[/yellow] {data['message']}")

        summary = train(config, store, out, dataset=dataset, resume=resume, reporter=report)
    if not is_main:
        return
    if json_out:
        print_json(summary)
    else:
        best = summary["best"]
        out_console.print(f"trained {summary['dataset']} for {summary['epochs']} epochs ({summary['global_step']} steps); "
                          f"best {best['metric']} {best['value']:.5f} at epoch {best['epoch'] + 1}; run in {out}", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("train", no_args_is_help=True)(train_command)
