"""``fdtools animate AUDIO... --out DIR``: speech to a file for your rig (sample, retarget, export in one)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from fdtools.cli._common import MAX_SAMPLES, SEED_MAX, err_console, out_console, print_json, progress


def animate_command(
    audio: list[Path] = typer.Argument(..., help="Audio files (wav/flac/ogg/mp3, any rate) or folders of them."),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder (created; must be absent or empty unless --overwrite)."),
    model: str = typer.Option("facegood-starter", "--model", "-m", help="Trained run, exported run or bundled model: whatever `fdtools sample` takes."),
    rig: Optional[str] = typer.Option(None, "--rig", "-r", help="Name set (default arkit52), retarget map file or bundled map, or a rig file (glTF/GLB, USD, text list) matched by name."),
    fmt: str = typer.Option("livelink", "--format", "-f", help="livelink | glb | gltf | usd | maya | maya-csv | npy (obj | ply for vertex models)."),
    subject: Optional[str] = typer.Option(None, "--subject", "-s", help="Training subject (speaking style) to condition on (default: the model's)."),
    num_samples: int = typer.Option(1, "--num-samples", "-k", min=1, max=MAX_SAMPLES, help="Different takes of each clip."),
    blinks: Optional[bool] = typer.Option(None, "--blinks/--no-blinks", help="Seeded blinks and eye darts where the model leaves the eyes still (default: on for ARKit output)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, max=SEED_MAX, help="Base seed of sampling and blinks (default: the model's)."),
    keep_store: bool = typer.Option(False, "--keep-store", help="Keep the intermediate stores in OUT/stores/."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace OUT if it holds anything (only once everything is written)."),
    head: Optional[str] = typer.Option(None, "--head", help="Joint models: the head (dataset) to animate."),
    device: str = typer.Option("cpu", "--device", help="cpu or cuda."),
    json_out: bool = typer.Option(False, "--json", help="Print what was written as JSON."),
) -> None:
    """Animate speech for your rig in one command: e.g. a wav to a CSV Unreal's Live Link Face importer reads."""
    from fdtools.animate import plan_animate, run_animate
    from fdtools.outputs import check_output_folder

    check_output_folder(out)
    plan = plan_animate(audio, out, model=model, rig=rig, fmt=fmt, subject=subject, num_samples=num_samples, seed=seed, blinks=blinks,
                        keep_store=keep_store, overwrite=overwrite, device=device, head=head)
    if plan.rig is not None and plan.rig.unmatched and not json_out:
        err_console.print(f"  [yellow]warning:[/yellow] {len(plan.rig.unmatched)} rig target(s) no model channel matched, held at 0: "
                          f"{', '.join(plan.rig.unmatched)}", highlight=False, soft_wrap=True)
    with progress(transient=True) as bar:
        task = bar.add_task(f"animate {len(plan.clips)} clip(s)", total=plan.work_units)
        result = run_animate(plan, on_unit=lambda label: bar.update(task, advance=1, description=label))
    if json_out:
        print_json(result)
        return
    for note in result["notes"]:
        err_console.print(f"  [yellow]note:[/yellow] {note}", highlight=False, soft_wrap=True)
    route = " -> ".join(["model"] + (result["rig"]["maps"] if result["rig"] else []))
    blinked = sum(s["blinks"] for s in (result["blinks"] or {}).get("sequences", {}).values())
    out_console.print(f"{len(result['sequences'])} sequence(s) from {len(result['clips'])} clip(s) ({result['audio_seconds']:.1f} s of audio), "
                      f"channels {route}, {blinked} blinks added -> {result['out']} ({result['format']})", highlight=False)
    for name in result["files"]:
        out_console.print(f"  {Path(result['out']) / name}", highlight=False)
    for store in result["stores"]:
        out_console.print(f"  store kept: {store}", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("animate", no_args_is_help=True)(animate_command)
