"""``fdtools regions TEMPLATE --out DIR --lips IDS ...``: region files for your own template."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from fdtools.cli._common import out_console, print_json

SPEC_HELP = "comma-separated landmark vertex ids, optionally '@RADIUS' (fraction of the bounding-box diagonal, default 0.1)"


def _parse(name: str, spec: str) -> tuple[list[int], float | None]:
    from fdtools.errors import ConfigError

    ids_text, _, radius_text = spec.partition("@")
    try:
        ids = [int(v) for v in ids_text.replace(" ", "").split(",") if v]
        radius = float(radius_text) if radius_text else None
    except ValueError:
        raise ConfigError(f"--{name.replace('_', '-')} {spec!r}: expected {SPEC_HELP}, e.g. 120,164@0.08") from None
    return ids, radius


def regions_command(
    template: Path = typer.Argument(..., exists=True, dir_okay=False, help="Neutral template mesh (OBJ/PLY with faces)."),
    out: Path = typer.Option(..., "--out", "-o", help="Folder for the region files (pass it to `fdtools ingest ... --regions`)."),
    lips: Optional[str] = typer.Option(None, "--lips", help=f"Lip landmarks -> lve.txt: {SPEC_HELP}."),
    upper_face: Optional[str] = typer.Option(None, "--upper-face", help=f"Upper-face landmarks -> fdd.txt: {SPEC_HELP}."),
    neck: Optional[str] = typer.Option(None, "--neck", help=f"Neck landmarks -> neck.txt: {SPEC_HELP}."),
    json_out: bool = typer.Option(False, "--json", help="Print the region sizes as JSON."),
) -> None:
    """Derive lips / upper-face / neck regions by geodesic distance from a few landmark vertices (pymeshlab)."""
    from fdtools.errors import ConfigError
    from fdtools.formats.geodesic_regions import derive_regions, write_regions
    from fdtools.formats.meshes import read_mesh

    specs = {name: spec for name, spec in (("lips", lips), ("upper_face", upper_face), ("neck", neck)) if spec}
    if not specs:
        raise ConfigError("give at least one of --lips, --upper-face, --neck")
    landmarks, radii = {}, {}
    for name, spec in specs.items():
        landmarks[name], radius = _parse(name, spec)
        if radius is not None:
            radii[name] = radius
    vertices, faces = read_mesh(template, need_faces=True)
    regions = derive_regions(vertices, faces, landmarks, radii, where=str(template))
    files = write_regions(out, regions)
    summary = {"template": str(template), "vertices": len(vertices), "regions": {k: len(v) for k, v in regions.items()},
               "files": [str(f) for f in files]}
    if json_out:
        print_json(summary)
    else:
        out_console.print(f"{out}: " + ", ".join(f"{k} {v} vertices" for k, v in summary["regions"].items())
                          + f" of {len(vertices)}", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("regions", no_args_is_help=True)(regions_command)
