"""Store commands: ``info``, ``validate``, ``pack``."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from fdtools.cli._common import err_console, fail, out_console, print_json


def info(
    store: str = typer.Argument(..., help="Store directory, packed .zip, or fsspec URL (https://, s3://, hf://...)."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Summarise a store: datasets, kind, fps, sequence/frame counts, duration, subjects, channels, splits, size."""
    from fdtools.store.info import store_summary

    summary = store_summary(store)
    if json_out:
        print_json(summary)
        return
    size = "remote" if summary["size_bytes"] is None else f"{summary['size_bytes'] / 1e6:.1f} MB on disk"
    out_console.print(f"[bold]{summary['path']}[/bold]  format v{summary['format_version']}  {size}")
    for ds in summary["datasets"]:
        table = Table(title=f"dataset {ds['name']} ({ds['kind']}, {ds['source_format']})", show_header=False, title_justify="left")
        table.add_row("fps", ", ".join(f"{f:g}" for f in ds["fps_values"]))
        table.add_row("units / normalisation", f"{ds['units']} / {ds['normalization']}")
        table.add_row("sequences / frames", f"{ds['sequences']} / {ds['frames']}")
        table.add_row("duration", f"{ds['duration_s'] / 60:.2f} min (audio {ds['audio_s'] / 60:.2f} min)")
        table.add_row("subjects", f"{len(ds['subjects'])}: {' '.join(ds['subjects'][:16])}{' ...' if len(ds['subjects']) > 16 else ''}")
        if ds["kind"] == "vertex":
            table.add_row("vertices / faces", f"{ds['vertices']} / {ds['faces']} ({ds['topology_id']})")
            table.add_row("regions", ", ".join(f"{k} ({v})" for k, v in ds["regions"].items()) or "none")
        else:
            table.add_row("channels", f"{ds['channels']}: {' '.join(ds['channel_names'][:8])} ...")
            table.add_row("channel groups", ", ".join(f"{k} ({v})" for k, v in ds["channel_groups"].items()) or "none")
        splits = "; ".join(f"{s}: " + " ".join(f"{k}={v}" for k, v in c.items()) for s, c in ds["splits"].items())
        table.add_row("splits", splits or "none")
        if ds["features"]:
            table.add_row("cached features", ", ".join(f"{k} ({v}-d)" for k, v in ds["features"].items()))
        if ds["skipped"]:
            table.add_row("skipped at ingest", str(ds["skipped"]))
        out_console.print(table)


def validate(
    store: str = typer.Argument(..., help="Store directory, packed .zip, or fsspec URL."),
    json_out: bool = typer.Option(False, "--json", help="Print {valid, problems} as JSON."),
    quick: bool = typer.Option(False, "--quick", help="Check chunk files' presence and sizes only; skip reading the data (checksums, NaN/Inf)."),
) -> None:
    """Check a store completely (every chunk against its checksum); exit non-zero and list every problem found."""
    from fdtools.store.reader import is_url
    from fdtools.store.validate import validate_store, writes_in_progress

    problems = validate_store(store, quick=quick)
    in_progress = [] if is_url(store) else writes_in_progress(store)
    if in_progress and not json_out:  # a live writer's partial dataset is not debris
        err_console.print(f"note: a write is in progress beside the store ({', '.join(in_progress)}); it is not part of the store yet", highlight=False)
    if json_out:
        print_json({"store": str(store), "valid": not problems, "problems": problems, "writes_in_progress": in_progress})
    elif problems:
        for problem in problems:
            err_console.print(f"  - {problem}", highlight=False, soft_wrap=True)
    if problems:
        if not json_out:
            fail(f"{store}: {len(problems)} problem(s) found")
        raise typer.Exit(1)
    if not json_out:
        out_console.print(f"{store}: valid")


def pack(
    store: Path = typer.Argument(..., help="Store directory."),
    out: Path = typer.Option(..., "--out", "-o", help="Output .zip path."),
) -> None:
    """Write a zipped read-only copy of a store (open it with fdtools.open_store('x.zip'))."""
    from fdtools.store.pack import pack_store

    pack_store(store, out)
    out_console.print(f"packed {store} -> {out}")


def register(app: typer.Typer) -> None:
    app.command()(info)
    app.command()(validate)
    app.command()(pack)
