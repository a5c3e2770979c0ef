"""``fdtools demo``: the embedded default job on synthetic data (what ``make demo`` runs)."""

from __future__ import annotations

from pathlib import Path

import typer

from fdtools.cli._common import err_console, print_json


def demo(
    out: Path = typer.Option(Path("demo"), "--out", "-o", help="Folder for the sources, the store and the runs."),
    train: bool = typer.Option(True, "--train/--no-train", help="Also train the demo pipelines (a few minutes on a CPU)."),
    epochs: int = typer.Option(None, "--epochs", min=1, max=100_000, help="Override the demo pipelines' epoch count."),
    joint: bool = typer.Option(False, "--joint/--no-joint", help="Also train joint-demo (one trunk, a BIWI and a BEAT head; about a minute more), score each head next to its single-dataset run and sample the real speech with every head."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Synthesize BIWI- and BEAT-format data, ingest it into one store, split, validate, train and evaluate."""
    from fdtools.demo import run_demo

    if joint and not train:
        raise typer.BadParameter("--joint trains a model; leave out --no-train", param_hint="--joint")
    summary = run_demo(out, train=train, epochs=epochs, joint=joint, log=lambda msg: err_console.print(f"[bold green]demo[/bold green] {msg}", highlight=False))
    if json_out:
        print_json(summary)


def register(app: typer.Typer) -> None:
    app.command()(demo)
