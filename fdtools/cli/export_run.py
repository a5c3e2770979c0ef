"""``fdtools export-run RUN --out DIR``: a portable, publishable copy of a training run."""

from __future__ import annotations

from pathlib import Path

import typer

from fdtools.cli._common import out_console, print_json


def export_run_command(
    run: Path = typer.Argument(..., help="Training run directory (holds best.pt / last.pt), or a bundled model's name (`fdtools models`; a local folder of that name wins)."),
    out: Path = typer.Option(..., "--out", "-o", help="New folder for the export (model.safetensors, config.json, README.md)."),
    checkpoint: str = typer.Option("best", "--checkpoint", "-c", help="best, last, or a checkpoint file."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Export a run as safetensors weights + JSON config + model card; load_run and sampling accept the folder."""
    from fdtools.train.export import export_run

    from fdtools.outputs import check_output_folder

    check_output_folder(out)
    summary = export_run(run, out, which=checkpoint)
    if json_out:
        print_json(summary)
    else:
        out_console.print(f"exported {run}/{summary['checkpoint']} to {out}: {summary['parameters']:,} parameters, "
                          f"{summary['bytes'] / 1e6:.1f} MB ({', '.join(summary['files'])})", highlight=False, soft_wrap=True)


def register(app: typer.Typer) -> None:
    app.command("export-run", no_args_is_help=True)(export_run_command)
