"""Helpers shared by the CLI modules: consoles, JSON output, progress bars, error exits."""

from __future__ import annotations

import json
import sys
from typing import Any

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn



SEED_MAX = 2**32 - 1  # numpy and torch seeds are 32-bit
MAX_SAMPLES = 64  # -k: different samples of each clip and condition


def _is_terminal(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


# Lines written to a file or pipe (`make demo > log`) are not wrapped at 80 columns mid-word.
err_console = Console(stderr=True, soft_wrap=not _is_terminal(sys.stderr))
out_console = Console(soft_wrap=not _is_terminal(sys.stdout))


def print_json(document: Any) -> None:
    """Write a JSON document to stdout (for scripts: ``--json``)."""
    sys.stdout.write(json.dumps(document, indent=2, default=_json_default) + "\n")
    sys.stdout.flush()


def _json_default(value: Any) -> Any:
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def fail(message: str, code: int = 1) -> None:
    """Stop the command with a one-line reason on stderr and a non-zero exit code."""
    err_console.print(f"[red]error:[/red] {message}", highlight=False, soft_wrap=True)
    raise typer.Exit(code)


def progress(transient: bool = False) -> Progress:
    """A rich progress bar on stderr (disabled automatically when stderr is not a terminal)."""
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=err_console,
        transient=transient,
        disable=_quiet(),
    )


def _quiet() -> bool:
    from fdtools.cli._logging import quiet

    return quiet()
