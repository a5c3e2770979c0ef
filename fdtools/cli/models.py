"""``fdtools models``: the models bundled with fdtools, usable wherever a RUN is expected."""

from __future__ import annotations

import typer

from fdtools.cli._common import out_console, print_json


def models_command(json_out: bool = typer.Option(False, "--json", help="Print the list as JSON.")) -> None:
    """List the bundled models: `fdtools sample NAME --audio speech.wav --out anim.zarr` uses one (a local folder of that name wins)."""
    from rich.table import Table

    from fdtools.models import describe_bundled

    rows = describe_bundled()
    if json_out:
        print_json({"models": rows})
        return
    if not rows:
        out_console.print("no bundled models in this installation")
        return
    table = Table("name", "data", "channels", "size", "about")
    for row in rows:
        table.add_row(row["name"], f"{row['dataset']} ({row['kind']})", str(row["channels"]), f"{row['bytes'] / 1e6:.1f} MB", row["summary"])
    out_console.print(table)


def register(app: typer.Typer) -> None:
    app.command("models")(models_command)
