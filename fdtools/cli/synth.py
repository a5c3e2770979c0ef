"""``fdtools synth <format> OUT``: write a byte-compatible synthetic source tree."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from fdtools.cli._common import out_console, print_json

synth_app = typer.Typer(help="Write byte-compatible synthetic source trees (audio-correlated lip motion, independent upper face).", no_args_is_help=True)


def _make_command(format_name: str) -> None:
    from fdtools.synth import get_synth

    write, defaults = get_synth(format_name)

    def command(
        out: Path = typer.Argument(..., help="Folder to write the source tree into."),
        subjects: int = typer.Option(defaults.get("subjects", 2), "--subjects", min=1, help="Number of subjects (the first N of the dataset's real subject list)."),
        sentences: int = typer.Option(defaults.get("sentences", 3), "--sentences", min=1, help="Sentences (or takes) per subject."),
        seconds: float = typer.Option(defaults.get("seconds", 3.0), "--seconds", min=0.5, help="Approximate length of each sequence in seconds."),
        vertices: int = typer.Option(defaults.get("vertices") or 0, "--vertices", min=0, help="Vertex count of a reduced procedural mesh (0 = the real topology; ignored for rig formats)."),
        seed: int = typer.Option(defaults.get("seed", 0), "--seed", help="Random seed."),
        json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    ) -> None:
        summary: dict[str, Any] = write(out, subjects=subjects, sentences=sentences, seconds=seconds, vertices=vertices or None, seed=seed)
        if json_out:
            print_json(summary)
        else:
            out_console.print(f"wrote synthetic {format_name} tree to {out}: " + ", ".join(f"{k}={v}" for k, v in summary.items() if not isinstance(v, (list, dict))))

    command.__doc__ = f"Synthetic {format_name} source tree."
    synth_app.command(name=format_name)(command)


def register(app: typer.Typer) -> None:
    from fdtools.synth import available_synth_formats

    for name in available_synth_formats():
        _make_command(name)
    app.add_typer(synth_app, name="synth")
