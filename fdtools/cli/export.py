"""``fdtools export STORE --format F --out DIR``: write sequences for engines and DCC tools."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from fdtools.cli._common import err_console, out_console, print_json, progress
from fdtools.export.motion_basis import DEFAULT_MAX_TARGETS, DEFAULT_TOLERANCE, THREEJS_MAX_MORPH_TARGETS


def export_command(
    store: Path = typer.Argument(..., help="Store to export from (ingested ground truth or sampled predictions)."),
    fmt: str = typer.Option(..., "--format", "-f", help="livelink | gltf | glb | usd | maya | maya-csv | obj | ply | npy."),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder (created); one file set per sequence."),
    dataset: Optional[str] = typer.Option(None, "--dataset", "-d", help="Dataset to export (may be left out when there is one)."),
    sequence: Optional[list[str]] = typer.Option(None, "--sequence", "-s", help="Sequence to export (repeatable; default: all)."),
    timecode_fps: int = typer.Option(60, "--timecode-fps", min=1, max=240, help="livelink: frame base of the FF timecode field (the app uses 60)."),
    timing: str = typer.Option("auto", "--timing", help="livelink: auto (a capture's stored timestamps when kept, else i/fps) or uniform (i/fps)."),
    model: Optional[Path] = typer.Option(None, "--model", help="gltf/glb: animate this glTF/GLB rig's own morph targets (matched by name) instead of a placeholder; usd: bind the animation to this rig's mesh and blend shapes (.usd*, .glb/.gltf, a folder of OBJ/PLY shapes, .npz)."),
    basis: Optional[Path] = typer.Option(None, "--basis", "-b", help="gltf/glb/usd, rig data: write this blendshape basis's mesh with its shapes, driven by the channels of their names."),
    clamp: bool = typer.Option(True, "--clamp/--no-clamp", help="livelink: clamp blendshape columns to [0, 1] as the app writes them (the count clamped is reported); rotations keep their range."),
    replace_animations: bool = typer.Option(False, "--replace-animations", help="gltf/glb with --model: drop the model's own animations (by default they are kept after ours, which is the first)."),
    fps: Optional[float] = typer.Option(None, "--fps", min=0.1, max=1000.0, help="Resample every sequence to this frame rate (linear), so keys land on the frames of a scene at that rate (e.g. Blender's 24); default: as stored."),
    vertex_tolerance: float = typer.Option(DEFAULT_TOLERANCE, "--vertex-tolerance", min=1e-9, max=0.5, help="gltf/glb, vertex data: largest vertex error allowed of the compact motion basis, as a fraction of the mesh's bounding-box diagonal (1e-4: 25 µm on a 25 cm head)."),
    max_morph_targets: int = typer.Option(DEFAULT_MAX_TARGETS, "--max-morph-targets", min=1, max=THREEJS_MAX_MORPH_TARGETS, help=f"gltf/glb, vertex data: most basis morph targets per mesh (three.js plays at most {THREEJS_MAX_MORPH_TARGETS})."),
    maya_node: str = typer.Option("blendShape1", "--maya-node", help="maya: blendShape node keyed for channels without a node name."),
    json_out: bool = typer.Option(False, "--json", help="Print the export report as JSON."),
) -> None:
    """Export sequences of a dataset: Live Link Face CSV, glTF/GLB, USD, Maya .anim / control CSV, OBJ/PLY, npy (+ audio)."""
    from fdtools.export import plan_export, run_export
    from fdtools.outputs import check_output_folder
    from fdtools.retarget.init import pick_dataset
    from fdtools.store.reader import open_store

    check_output_folder(out)  # not a file, not inside a store (the one read included), writable
    handle = open_store(store)
    ds = handle[pick_dataset(handle, dataset)]
    plan = plan_export(ds, fmt, sequences=list(sequence or []), options={"timecode_fps": timecode_fps, "timing": timing, "clamp": clamp, "maya_node": maya_node, "model": model, "basis": basis,
                                     "replace_animations": replace_animations, "fps": fps, "vertex_tolerance": vertex_tolerance,
                                     "max_morph_targets": max_morph_targets})
    with progress(transient=json_out) as bar:
        task = bar.add_task(f"export {ds.name} -> {fmt}", total=len(plan.names))
        report = run_export(plan, out, on_sequence=lambda _n: bar.advance(task))
    if json_out:
        print_json(report)
        return
    for note in report["notes"]:
        err_console.print(f"  [yellow]note:[/yellow] {note}", highlight=False, soft_wrap=True)
    n_files = sum(len(e["files"]) for e in report["sequences"])
    out_console.print(f"{store}/{ds.name} -> {out}: {len(report['sequences'])} sequences as {fmt} ({n_files} files, fps {plan.options.get('fps') or ds.fps:g})", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("export", no_args_is_help=True)(export_command)
