"""``fdtools retarget``: name sets, retarget maps (check / init / apply), the bundled maps, and rig <-> mesh
on a blendshape basis (mesh / solve)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich.table import Table

from fdtools.cli._common import err_console, fail, out_console, print_json, progress

retarget_app = typer.Typer(
    help="Retarget rig channels to a custom rig: built-in name sets, map files (check, init, apply), bundled maps; "
         "rig frames to meshes on a blendshape basis (mesh) and meshes back to rig weights (solve).",
    no_args_is_help=True,
)


@retarget_app.command("list")
def list_command(json_out: bool = typer.Option(False, "--json", help="Print the name sets and bundled maps as JSON.")) -> None:
    """List the built-in name sets and the bundled retarget maps."""
    from fdtools.retarget import NAME_SETS, bundled_maps, load_map

    maps = {name: load_map(path) for name, path in bundled_maps().items()}
    if json_out:
        print_json({
            "name_sets": {n: {"title": s.title, "count": len(s), "description": s.description, "names": list(s.names)} for n, s in NAME_SETS.items()},
            "bundled_maps": {n: {"source": m.source_name_set or m.source_name, "target": m.target_name, "targets": len(m.target_channels),
                                 "description": m.description, "path": m.path} for n, m in maps.items()},
        })
        return
    table = Table(title="name sets", show_header=True, header_style="bold", box=None, title_justify="left")
    for column in ("name", "count", "description"):
        table.add_column(column)
    for name, s in NAME_SETS.items():
        table.add_row(name, str(len(s)), s.description)
    out_console.print(table)
    table = Table(title="bundled maps (use the name as --map)", show_header=True, header_style="bold", box=None, title_justify="left")
    for column in ("name", "source -> target", "description"):
        table.add_column(column)
    for name, m in maps.items():
        table.add_row(name, f"{m.source_name_set or m.source_name} ({len(m.source_channels)}) -> {m.target_name} ({len(m.target_channels)})", m.description)
    out_console.print(table)


@retarget_app.command("check", no_args_is_help=True)
def check_command(
    map_file: str = typer.Argument(..., metavar="MAP", help="Retarget map file (YAML/JSON) or bundled map name."),
    target: Optional[Path] = typer.Option(None, "--target", "-t", help="Also check the map's targets against this rig file (or name set)."),
    store: Optional[Path] = typer.Option(None, "--store", help="Also check that this store's rig dataset has the map's sources."),
    dataset: Optional[str] = typer.Option(None, "--dataset", "-d", help="Dataset of --store (may be left out when there is one rig dataset)."),
    json_out: bool = typer.Option(False, "--json", help="Print {valid, problems, warnings} as JSON."),
) -> None:
    """Check a retarget map; list every problem at once (exit 1 if any)."""
    from fdtools.retarget.mapfile import RetargetMapError, check_against, check_map_document, read_map_document, resolve_map_path

    path = resolve_map_path(map_file)
    try:
        rmap, problems = check_map_document(read_map_document(path), str(path))
    except RetargetMapError as err:
        rmap, problems = None, err.problems
    if rmap is not None and (target is not None or store is not None):
        from fdtools.retarget.init import source_channels
        from fdtools.retarget.rigfiles import read_rig_channels

        rig = list(read_rig_channels(target).names) if target is not None else None
        channels = source_channels(str(store), dataset=dataset).names if store is not None else None
        problems = check_against(rmap, rig=rig, dataset_channels=channels)
    warnings = rmap.warnings if rmap is not None else []
    if json_out:
        print_json({"map": str(path), "valid": not problems, "problems": problems, "warnings": warnings})
        if problems:
            raise typer.Exit(1)
        return
    for problem in problems:
        err_console.print(f"  - {problem}", highlight=False, soft_wrap=True)
    if problems:
        fail(f"{path}: {len(problems)} problem(s) found")
    for warning in warnings:
        err_console.print(f"  [yellow]warning:[/yellow] {warning}", highlight=False, soft_wrap=True)
    assert rmap is not None
    out_console.print(f"{path}: valid ({len(rmap.source_channels)} source -> {len(rmap.target_channels)} target channels)", highlight=False)


@retarget_app.command("init", no_args_is_help=True)
def init_command(
    source: str = typer.Option(..., "--source", "-s", help="arkit52 | arkit61 | livelink | beat51 | mediapipe, or a STORE (its rig dataset's channels)."),
    target: Path = typer.Option(..., "--target", "-t", help="Target rig: glTF/GLB, USD, a text list (one name per line), a Maya control list, or a name set."),
    out: Path = typer.Option(..., "--out", "-o", help="Map file to write (.yaml or .json)."),
    dataset: Optional[str] = typer.Option(None, "--dataset", "-d", help="Dataset of a --source store (may be left out when there is one rig dataset)."),
    attributes: Optional[Path] = typer.Option(None, "--attributes", help="Attribute file of a Maya control list (default: <stem>2<suffix> beside it)."),
    cutoff: float = typer.Option(0.75, "--cutoff", min=0.0, max=1.0, help="Least similarity (0-1) for a fuzzy match."),
    name: Optional[str] = typer.Option(None, "--name", help="Map name (default: <source>-to-<rig file stem>)."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing map file."),
    json_out: bool = typer.Option(False, "--json", help="Print the matching report as JSON."),
) -> None:
    """Write a starter map by name matching (exact, canonical spelling, then fuzzy); report guesses and misses."""
    from fdtools.retarget.init import init_map, source_channels, summarize_matches
    from fdtools.retarget.mapfile import save_map
    from fdtools.retarget.rigfiles import read_rig_channels

    if out.exists() and not force:
        fail(f"{out}: exists (use --force to overwrite)")
    src = source_channels(source, dataset=dataset)
    rig = read_rig_channels(target, attributes=attributes)
    rmap, matches = init_map(src, rig, cutoff=cutoff, name=name)
    summary = summarize_matches(matches)
    save_map(rmap, out, header=f"Starter retarget map written by `fdtools retarget init`.\nReview the fuzzy guesses and the targets marked 'edit me', then run `fdtools retarget check {out}`.")
    if json_out:
        print_json({"map": str(out), "source": src.label, "target": str(target), "target_kind": rig.kind, "targets": len(rig.names), **summary})
        return
    counts = summary["counts"]
    out_console.print(f"{out}: {len(rig.names)} target channels from {rig.kind} {target}; "
                      + ", ".join(f"{counts.get(k, 0)} {k}" for k in ("exact", "canonical", "fuzzy")) + f", {counts.get('none', 0)} unmapped",
                      highlight=False)
    for m in summary["guessed"]:
        out_console.print(f"  guessed  {m['target']} <- {m['source']} (score {m['score']:.2f})", highlight=False)
    for m in summary["unmapped"]:
        hint = f" (closest: {', '.join(m['alternatives'])})" if m["alternatives"] else ""
        out_console.print(f"  unmapped {m['target']}: held at 0{hint}", highlight=False)
    if rig.names and not any(m.source for m in matches):
        err_console.print("  [yellow]warning:[/yellow] no target matched a source: `retarget check` refuses this map until its mappings are filled in",
                          highlight=False, soft_wrap=True)


@retarget_app.command("apply", no_args_is_help=True)
def apply_command(
    store: Path = typer.Argument(..., help="Store holding the rig dataset to retarget (ground truth or sampled predictions)."),
    map_file: str = typer.Option(..., "--map", "-m", help="Retarget map file or bundled map name (see `fdtools retarget list`)."),
    out: Path = typer.Option(..., "--out", "-o", help="Store to write (created, or a dataset added to it)."),
    dataset: Optional[str] = typer.Option(None, "--dataset", "-d", help="Dataset to retarget (may be left out when there is one rig dataset)."),
    name: Optional[str] = typer.Option(None, "--name", help="Name of the written dataset (default: the source dataset's)."),
    missing_sources: str = typer.Option("error", "--missing-sources", help="Map sources the dataset lacks: error, or zero (read as 0)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing dataset of that name in OUT."),
    json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Write a new store dataset of the target rig's channels (audio, timestamps, labels and splits kept)."""
    from fdtools.retarget.apply import plan_apply, run_apply
    from fdtools.retarget.mapfile import load_map

    plan = plan_apply(store, load_map(map_file), dataset=dataset, missing=missing_sources)
    with progress(transient=json_out) as bar:
        task = bar.add_task(f"retarget {plan.ds.name} ({plan.rmap.name})", total=len(plan.ds))
        report = run_apply(plan, out, name=name, overwrite=overwrite, on_sequence=lambda _n: bar.advance(task))
    if json_out:
        print_json(report)
        return
    for warning in report["warnings"]:
        err_console.print(f"  [yellow]warning:[/yellow] {warning}", highlight=False, soft_wrap=True)
    if report["missing_sources_zeroed"]:
        err_console.print(f"  [yellow]warning:[/yellow] read as 0 (absent from the dataset): {', '.join(report['missing_sources_zeroed'])}", highlight=False, soft_wrap=True)
    out_console.print(f"{report['source']} -> {report['store']}/{report['dataset']}: {report['sequences']} sequences, "
                      f"{report['channels']} channels (map {report['map']})" + (f", splits {', '.join(report['splits_copied'])}" if report["splits_copied"] else ""),
                      highlight=False)

BASIS_HELP = ("Blendshape basis: a folder (neutral OBJ/PLY + .npz of sparse deltas, or + one OBJ/PLY per shape), "
              "a .npz, a glTF/GLB with morph targets, a USD file with BlendShapes, or a store basis dataset.")


@retarget_app.command("basis", no_args_is_help=True)
def basis_command(
    basis: Path = typer.Argument(..., help=BASIS_HELP),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Also store the basis as a dataset of this store (rig datasets solved on it then name it)."),
    name: str = typer.Option("basis", "--name", help="Name of the stored basis dataset."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing dataset of that name in OUT."),
    json_out: bool = typer.Option(False, "--json", help="Print the basis summary as JSON."),
) -> None:
    """Read a blendshape basis and show what it holds (vertices, faces, shapes, regions); --out stores it as a dataset."""
    from fdtools.basis import read_basis, write_basis_dataset
    from fdtools.basis.storage import basis_digest

    rig = read_basis(basis)
    summary = {"basis": rig.source, "sha256": basis_digest(rig), "vertices": rig.n_vertices, "faces": 0 if rig.faces is None else len(rig.faces),
               "units": rig.units, "shapes": list(rig.names), "regions": {k: len(v) for k, v in rig.regions.items()},
               "channel_groups": {g: len(m) for g, m in rig.shape_groups().items()}}
    if out is not None:
        write_basis_dataset(rig, out, name, overwrite=overwrite)
        summary["stored"] = f"{out}/{name}"
    if json_out:
        print_json(summary)
        return
    out_console.print(f"{rig.source}: {rig.n_vertices} vertices, {summary['faces']} triangles, {rig.n_shapes} shapes "
                      f"({', '.join(rig.names[:8])}{' ...' if rig.n_shapes > 8 else ''})"
                      + (f"; stored as {summary['stored']}" if out is not None else ""), highlight=False)


@retarget_app.command("mesh", no_args_is_help=True)
def mesh_command(
    store: Path = typer.Argument(..., help="Store holding the rig dataset (ground truth or sampled predictions)."),
    basis: Path = typer.Option(..., "--basis", "-b", help=BASIS_HELP),
    out: Path = typer.Option(..., "--out", "-o", help="Store to write the vertex dataset into (created, or a dataset added)."),
    dataset: Optional[str] = typer.Option(None, "--dataset", "-d", help="Rig dataset (may be left out when there is one)."),
    name: Optional[str] = typer.Option(None, "--name", help="Name of the written dataset (default: the source dataset's)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing dataset of that name in OUT."),
    json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Evaluate rig frames on a blendshape basis: a vertex dataset (channels matched to shapes by name, eyeBlinkLeft = eyeBlink_L)."""
    from fdtools.basis import read_basis
    from fdtools.retarget.basis import run_mesh

    rig = read_basis(basis)
    with progress(transient=json_out) as bar:
        task = bar.add_task(f"mesh on {basis.name}", total=None)
        report = run_mesh(store, rig, out, dataset=dataset, name=name, overwrite=overwrite, on_sequence=lambda _n: bar.advance(task))
    if json_out:
        print_json(report)
        return
    if report["shapes_held_at_zero"]:
        err_console.print(f"  [yellow]note:[/yellow] shapes no channel drives (held at 0): {', '.join(report['shapes_held_at_zero'])}", highlight=False, soft_wrap=True)
    if report["channels_unused"]:
        err_console.print(f"  [yellow]note:[/yellow] channels no shape takes: {', '.join(report['channels_unused'])}", highlight=False, soft_wrap=True)
    out_console.print(f"{report['source']} -> {report['store']}/{report['dataset']}: {report['sequences']} sequences, {report['frames']} frames "
                      f"of {report['vertices']} vertices ({report['shapes_driven']} shapes driven)", highlight=False)


@retarget_app.command("solve", no_args_is_help=True)
def solve_command(
    store: Path = typer.Argument(..., help="Store holding the vertex dataset (of the basis's topology)."),
    basis: Path = typer.Option(..., "--basis", "-b", help=BASIS_HELP),
    out: Path = typer.Option(..., "--out", "-o", help="Store to write the rig dataset into (created, or a dataset added)."),
    dataset: Optional[str] = typer.Option(None, "--dataset", "-d", help="Vertex dataset (may be left out when there is one)."),
    name: Optional[str] = typer.Option(None, "--name", help="Name of the written dataset (default: the source dataset's)."),
    channels: str = typer.Option("auto", "--channels", help="Channels to write: auto (ARKit names for ARKit shapes), shapes (the basis's names), or a name set (arkit52, livelink ...)."),
    mask: Optional[str] = typer.Option(None, "--mask", help="Fit only these vertices: a region of the dataset or basis, or a channel group (mouth, upper_face, jaw, eyes ...)."),
    neutral: str = typer.Option("basis", "--neutral", help="Offsets from: basis (its neutral) or template (each subject's template: another identity of the same topology)."),
    l2: float = typer.Option(0.0, "--l2", min=0.0, max=1e6, help="L2 weight regularisation (relative to one shape's squared norm on the mask)."),
    l1: float = typer.Option(0.0, "--l1", min=0.0, max=1e6, help="L1 (sparsity) weight regularisation."),
    smooth: float = typer.Option(0.0, "--smooth", min=0.0, max=1e6, help="Temporal smoothness: penalty on frame-to-frame weight changes."),
    symmetry: float = typer.Option(0.0, "--symmetry", min=0.0, max=1e6, help="Penalty on left/right pairs (eyeBlinkLeft/Right ...) differing."),
    exclusive: float = typer.Option(0.0, "--exclusive", min=0.0, max=1e6, help="Penalty on mutually exclusive pairs (jawLeft/jawRight, mouthSmile/mouthFrown ...) both active."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing dataset of that name in OUT."),
    json_out: bool = typer.Option(False, "--json", help="Print the result (with per-sequence residuals) as JSON."),
) -> None:
    """Fit per-frame blendshape weights in [0, 1] to a vertex sequence (bounded least squares): a rig dataset that names its basis."""
    from fdtools.basis import SolveOptions, read_basis
    from fdtools.retarget.basis import run_solve

    options = SolveOptions(l2=l2, l1=l1, smooth=smooth, symmetry=symmetry, exclusive=exclusive)
    options.check()
    rig = read_basis(basis)
    with progress(transient=json_out) as bar:
        task = bar.add_task(f"solve on {basis.name}", total=None)
        report = run_solve(store, rig, out, dataset=dataset, name=name, channels=channels, mask=mask, neutral=neutral, options=options,
                           overwrite=overwrite, on_sequence=lambda _n: bar.advance(task))
    if json_out:
        print_json(report)
        return
    if report["unobservable_channels"]:
        err_console.print(f"  [yellow]note:[/yellow] held at 0 (no shape moves the fitted vertices): {', '.join(report['unobservable_channels'])}",
                          highlight=False, soft_wrap=True)
    solve = report["solve"]
    if solve["unconverged_frames"]:
        err_console.print(f"  [yellow]warning:[/yellow] {solve['unconverged_frames']} frame(s) stopped at the iteration limit", highlight=False)
    out_console.print(f"{report['source']} -> {report['store']}/{report['dataset']}: {report['sequences']} sequences, {solve['frames']} frames, "
                      f"{len(report['channels'])} channels; residual rms mean {solve['residual_rms_mean']:.3g}, max {solve['residual_rms_max']:.3g} "
                      "(basis units)", highlight=False)


def register(app: typer.Typer) -> None:
    app.add_typer(retarget_app, name="retarget")
