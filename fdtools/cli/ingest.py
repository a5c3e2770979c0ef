"""``fdtools ingest <format> SRC --out STORE``: one sub-command per registered source format.

Each format's sub-command is generated from its reader's ``options`` declaration, so a new format
gets a fully documented command without touching this file.
"""

from __future__ import annotations

import inspect
import shlex
import sys
from pathlib import Path
from typing import Any, Optional

import enum

import typer

from fdtools.cli._common import err_console, out_console, print_json, progress

class Executor(str, enum.Enum):
    local = "local"
    processes = "processes"
    dask = "dask"


ingest_app = typer.Typer(help="Convert a source dataset, in its released on-disk format, into a store.", no_args_is_help=True)


def _run(format_name: str, source: str, out: str, name: str | None, workers: int, skip_bad: bool, regions: Path | None, overwrite: bool, max_mismatch: float, json_out: bool, options: dict[str, Any], follow_symlinks: bool = False, strict: bool = False,
         executor: str | None = None, scheduler: str | None = None) -> None:
    from fdtools.ingest import ingest

    with progress() as bar:
        task = bar.add_task(f"ingest {format_name}", total=None)

        def on_progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        report = ingest(
            format_name, source, out, name=name, options=options, regions=regions, workers=workers, executor=executor, scheduler=scheduler, skip_bad=skip_bad, strict=strict,
            overwrite=overwrite, max_mismatch=max_mismatch, follow_symlinks=follow_symlinks, command=shlex.join(["fdtools"] + sys.argv[1:]), on_progress=on_progress,
        )
    result = report.as_dict()
    if json_out:
        print_json(result)
        return
    out_console.print(
        f"{report.dataset}: {report.n_sequences} sequences, {report.n_frames} frames written to {report.store}"
        f" in {report.seconds:.1f} s" + (f" (resumed after {report.resumed_from})" if report.resumed_from else "")
    )
    if report.alignment:
        counts = ", ".join(f"{n} {kind}" for kind, n in sorted(report.alignment.items()))
        out_console.print(f"audio alignment: {counts}; {report.padded_samples} samples of silence padded, "
                          f"{report.trimmed_frames} frames trimmed (see each sequence's notes)", highlight=False)
    for warning in report.warnings:
        err_console.print(f"[yellow]warning:[/yellow] {warning}", highlight=False, soft_wrap=True)
    if report.skipped:
        err_console.print(f"[yellow]skipped {len(report.skipped)} item(s):[/yellow]")
        for item in report.skipped:
            err_console.print(f"  - {item['name']}: {item['source']}: {item['reason']}", highlight=False, soft_wrap=True)


def _make_command(format_name: str) -> None:
    from fdtools.formats import get_reader

    reader = get_reader(format_name)
    P = inspect.Parameter
    params = [
        P("source", P.KEYWORD_ONLY, annotation=str, default=typer.Argument(..., help=f"Root of the {format_name} source tree (a path or a file:// URL).")),
        P("out", P.KEYWORD_ONLY, annotation=str, default=typer.Option(..., "--out", "-o", help="Store to write (created when missing; a path or a file:// URL).")),
        P("name", P.KEYWORD_ONLY, annotation=str, default=typer.Option(None, "--name", help=f"Dataset name in the store (default: {format_name}).")),
        P("workers", P.KEYWORD_ONLY, annotation=int, default=typer.Option(1, "--workers", "-j", min=1, max=256, help="Parallel reader processes (the process pool, or the local Dask cluster's workers).")),
        P("executor", P.KEYWORD_ONLY, annotation=Optional[Executor], default=typer.Option(None, "--executor", help="local | processes | dask (default: local for one worker, processes for more, dask with --scheduler).")),
        P("scheduler", P.KEYWORD_ONLY, annotation=Optional[str], default=typer.Option(None, "--scheduler", help="Address of a running Dask scheduler (tcp://host:8786); source and store must be on a filesystem all its workers mount.")),
        P("skip_bad", P.KEYWORD_ONLY, annotation=bool, default=typer.Option(False, "--skip-bad", help="Skip unreadable items (recorded in the store's provenance) instead of failing.")),
        P("strict", P.KEYWORD_ONLY, annotation=bool, default=typer.Option(False, "--strict", help="Make every warning an error: a file of the tree that is not read, audio trimmed to the frames, filled frames.")),
        P("regions", P.KEYWORD_ONLY, annotation=Path, default=typer.Option(None, "--regions", help="Folder of region files (lve.txt, fdd.txt, MeshTalk masks) to attach.")),
        P("overwrite", P.KEYWORD_ONLY, annotation=bool, default=typer.Option(False, "--overwrite", help="Replace a dataset of the same name.")),
        P("max_mismatch", P.KEYWORD_ONLY, annotation=float, default=typer.Option(0.5, "--max-mismatch", min=0.0, max=3600.0, help="Warn when audio and frames differ by more than this many seconds.")),
        P("json_out", P.KEYWORD_ONLY, annotation=bool, default=typer.Option(False, "--json", help="Print the ingest report as JSON.")),
        P("follow_symlinks", P.KEYWORD_ONLY, annotation=bool, default=typer.Option(False, "--follow-symlinks", help="Read source files that are symlinks to outside the source tree (refused by default).")),
    ]
    for opt in reader.options:
        flag = "--" + opt.name.replace("_", "-")
        annotation: Any = opt.type
        default_value = opt.default
        if opt.choices:  # typer validates Enum choices and lists them in --help
            annotation = enum.Enum(f"{format_name}_{opt.name}", {c: c for c in opt.choices}, type=str)
            default_value = annotation(opt.default) if opt.default is not None else None
        if opt.type is bool:
            default = typer.Option(opt.default, f"{flag}/--no-{opt.name.replace('_', '-')}", help=opt.help)
        elif opt.bounds is not None:
            default = typer.Option(default_value, flag, min=opt.bounds[0], max=opt.bounds[1], help=opt.help)
        else:
            default = typer.Option(default_value, flag, help=opt.help)
        params.append(P(opt.name, P.KEYWORD_ONLY, annotation=annotation, default=default))
    option_names = [o.name for o in reader.options]

    def command(**kwargs: Any) -> None:
        options = {k: (v.value if isinstance(v, enum.Enum) else v) for k, v in ((k, kwargs.pop(k)) for k in option_names)}
        _run(format_name, kwargs["source"], kwargs["out"], kwargs["name"], kwargs["workers"], kwargs["skip_bad"], kwargs["regions"], kwargs["overwrite"], kwargs["max_mismatch"], kwargs["json_out"], options, kwargs["follow_symlinks"], kwargs["strict"],
             kwargs["executor"].value if kwargs["executor"] else None, kwargs["scheduler"])

    command.__signature__ = inspect.Signature(params)  # type: ignore[attr-defined]
    command.__doc__ = f"{reader.description}"
    ingest_app.command(name=format_name)(command)


def register(app: typer.Typer) -> None:
    from fdtools.formats import available_formats

    for format_name in available_formats():
        try:
            _make_command(format_name)
        except ImportError as err:  # a format whose optional dependency is missing stays listed in the error
            err_console.print(f"[yellow]format {format_name} unavailable: {err}[/yellow]")
    app.add_typer(ingest_app, name="ingest")
