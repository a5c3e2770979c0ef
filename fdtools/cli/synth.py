"""``fdtools synth <format> OUT``: write a byte-compatible synthetic source tree.

The default is a small tree that writes in seconds; ``--full`` writes the release's size, printing
a measured size estimate first and a progress bar (bytes written against that estimate) meanwhile.
"""

from __future__ import annotations

import shutil
import threading
from pathlib import Path
from typing import Any, Optional

import typer

from fdtools.cli._common import SEED_MAX, err_console, fail, out_console, print_json

synth_app = typer.Typer(help="Write byte-compatible synthetic source trees (audio-correlated lip motion, independent upper face).", no_args_is_help=True)


def _write_with_progress(write, out: Path, sizes: dict[str, Any], estimate: int) -> dict[str, Any]:
    """Run ``write`` while a thread reports the bytes under ``out`` against ``estimate``."""
    from fdtools.synth.sizing import tree_bytes

    from rich.progress import BarColumn, DownloadColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    done = threading.Event()
    columns = (TextColumn("[bold]{task.description}"), BarColumn(), DownloadColumn(), TimeElapsedColumn(), TimeRemainingColumn())
    from fdtools.cli._logging import quiet

    with Progress(*columns, console=err_console, disable=quiet()) as bar:
        task = bar.add_task(f"writing {out}", total=estimate)

        def poll() -> None:
            while not done.wait(1.0):
                bar.update(task, completed=min(tree_bytes(out), estimate))

        watcher = threading.Thread(target=poll, daemon=True)
        watcher.start()
        try:
            summary = write(out, **sizes)
        finally:
            done.set()
            watcher.join()
        bar.update(task, completed=estimate)
    return summary


def _make_command(format_name: str) -> None:
    from fdtools.synth import full_sizes, get_synth

    write, defaults = get_synth(format_name)
    full = full_sizes(format_name)

    def shown(key: str) -> str:
        small = defaults.get(key)
        return f"default {small}" + (f", --full {full[key]}" if full else "")

    def command(
        out: Path = typer.Argument(..., help="Folder to write the source tree into."),
        full_size: bool = typer.Option(False, "--full", help="The release's size (prints a size estimate first; can be gigabytes)." if full else "Not available: this format has no released dataset to match."),
        subjects: Optional[int] = typer.Option(None, "--subjects", min=1, max=1000, help=f"Number of subjects (the first N of the dataset's real subject list; {shown('subjects')})."),
        sentences: Optional[int] = typer.Option(None, "--sentences", min=1, max=10_000, help=f"Sentences (or takes) per subject ({shown('sentences')})."),
        seconds: Optional[float] = typer.Option(None, "--seconds", min=0.5, max=3600.0, help=f"Approximate length of each sequence in seconds ({shown('seconds')})."),
        vertices: Optional[int] = typer.Option(None, "--vertices", min=0, max=1_000_000, help="Vertex count of a reduced procedural mesh (default: the real topology; ignored for rig formats)."),
        seed: Optional[int] = typer.Option(None, "--seed", min=0, max=SEED_MAX, help="Random seed (default 0)."),
        json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    ) -> None:
        from fdtools.synth.sizing import estimate_tree_bytes, human_bytes, tree_bytes

        if full_size and full is None:
            fail(f"synth {format_name}: --full needs a released dataset's size and {format_name} has none; give --subjects/--sentences/--seconds")
        given = {"subjects": subjects, "sentences": sentences, "seconds": seconds, "vertices": vertices, "seed": seed}
        sizes = {**(full if full_size else defaults), **{k: v for k, v in given.items() if v is not None}}
        sizes["vertices"] = sizes.get("vertices") or None
        if full_size:
            estimate = estimate_tree_bytes(write, sizes)
            free = shutil.disk_usage(next(p for p in (out, *out.absolute().parents) if p.exists())).free
            err_console.print(f"synth {format_name} --full: {sizes['subjects']} subjects x {sizes['sentences']} sequences of about "
                              f"{sizes['seconds']:g} s; estimated size {human_bytes(estimate)} ({human_bytes(free)} free)", highlight=False, soft_wrap=True)
            if estimate > free:
                fail(f"{out}: the full {format_name} tree needs about {human_bytes(estimate)} but only {human_bytes(free)} is free")
            summary = _write_with_progress(write, out, sizes, estimate)
        else:
            summary = write(out, **sizes)
        summary = {**summary, "bytes": tree_bytes(out)}
        if json_out:
            print_json(summary)
        else:
            out_console.print(f"wrote synthetic {format_name} tree to {out} ({human_bytes(summary['bytes'])}): "
                              + ", ".join(f"{k}={v}" for k, v in summary.items() if k != "bytes" and not isinstance(v, (list, dict))), highlight=False, soft_wrap=True)

    command.__doc__ = f"Synthetic {format_name} source tree (small by default; --full for the release's size)." if full else \
        f"Synthetic {format_name} source tree."
    synth_app.command(name=format_name)(command)


def register(app: typer.Typer) -> None:
    from fdtools.synth import available_synth_formats

    for name in available_synth_formats():
        _make_command(name)
    app.add_typer(synth_app, name="synth")
