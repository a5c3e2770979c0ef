"""``fdtools render STORE --sequence NAME --out X.mp4``: a preview video of one sequence, predictions beside it."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from fdtools.cli._common import out_console, print_json, progress


def render(
    store: Path = typer.Argument(..., help="Store directory (or packed .zip)."),
    sequence: str = typer.Option(..., "--sequence", "-s", help="Sequence name, e.g. F1_e01 (see `fdtools view` or the store's table)."),
    out: Path = typer.Option(..., "--out", "-o", help="Output .mp4 (H.264 video, AAC audio)."),
    dataset: Optional[str] = typer.Option(None, "--dataset", "-d", help="Dataset (default: the only one, or the one holding the sequence)."),
    compare: List[str] = typer.Option([], "--compare", "-c", help="Another panel, STORE2[:NAME] (NAME defaults to --sequence; ':NAME' is a sequence of STORE). Repeatable."),
    size: int = typer.Option(512, "--size", min=16, max=8192, help="Panel size in pixels (vertex data: square panels)."),
    shading: str = typer.Option("smooth", "--shading", help="Mesh shading: smooth or flat."),
    color: str = typer.Option("none", "--color", help="Vertex colouring: none, error (distance to the first panel) or motion-std (per-vertex std over the clip)."),
    color_max: Optional[float] = typer.Option(None, "--color-max", min=1e-9, max=1e9, help="Top of the colour scale (default: 99th percentile over the clip)."),
    azimuth: float = typer.Option(0.0, "--azimuth", min=-360.0, max=360.0, help="Camera turn about the vertical axis, degrees (0 = frontal)."),
    start: float = typer.Option(0.0, "--start", min=0.0, max=86_400.0, help="Start time in seconds."),
    seconds: Optional[float] = typer.Option(None, "--seconds", min=0.01, max=86_400.0, help="Clip length in seconds (default: to the end)."),
    window: float = typer.Option(8.0, "--window", min=0.1, max=3600.0, help="Rig data: seconds of curves shown per page."),
    renderer: str = typer.Option("auto", "--renderer", help="Mesh renderer: cpu (numba rasteriser, no OpenGL needed), gl (moderngl on EGL) or auto (cpu)."),
    basis: Optional[Path] = typer.Option(None, "--basis", "-b", help="Rig data: blendshape head to pose (default: $FDTOOLS_BASIS, else the ICT head of the shared data when present, else the schematic face)."),
    head: bool = typer.Option(True, "--head/--no-head", help="Rig data: pose a blendshape head (--no-head: the schematic face)."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Render a sequence to an mp4 with its audio: shaded meshes for vertex data, channel curves and a posed head for rig data."""
    from fdtools.render import render_sequence

    with progress(transient=True) as bar:
        task = bar.add_task(f"render {sequence}", total=None)
        summary = render_sequence(store, sequence, out, dataset=dataset, compare=compare, size=size, shading=shading, color=color,
                                  color_max=color_max, azimuth=azimuth, start=start, seconds=seconds, window=window, renderer=renderer, basis=basis, head=head,
                                  on_frame=lambda done, total: bar.update(task, completed=done, total=total))
    if json_out:
        print_json(summary)
    else:
        out_console.print(f"{summary['out']}: {summary['frames']} frames at {summary['fps']:g} fps, {summary['width']}x{summary['height']}, "
                          f"audio {'yes' if summary['audio'] else 'none'} ({summary['frames_per_second']:.1f} frames/s)")


def register(app: typer.Typer) -> None:
    app.command()(render)
