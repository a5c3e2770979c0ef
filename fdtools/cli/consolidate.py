"""``fdtools consolidate STORE``: consolidated metadata for publishing a store to many readers."""

from __future__ import annotations

from pathlib import Path

import typer

from fdtools.cli._common import out_console, print_json


def consolidate_command(
    store: Path = typer.Argument(..., exists=True, file_okay=False, help="Local store directory (the single writer's copy)."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Copy every node's metadata into the root zarr.json, so URL readers open the store in one request.

    Later fdtools writes (datasets, splits, features) keep it current.
    """
    from fdtools.store.consolidate import consolidate

    summary = consolidate(store)
    if json_out:
        print_json(summary)
    else:
        out_console.print(f"{store}: consolidated metadata of {summary['nodes']} nodes ({summary['datasets']} datasets)", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("consolidate", no_args_is_help=True)(consolidate_command)
