"""``fdtools split STORE --scheme NAME``: write a reproducible split into a store; ``--list`` the schemes."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any, Optional

import typer
from rich.markup import escape
from rich.table import Table

from fdtools.cli._common import SEED_MAX, err_console, fail, out_console, print_json


def _parse_params(pairs: list[str]) -> dict[str, str]:
    params: dict[str, str] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            fail(f"--param expects KEY=VALUE, got {pair!r}")
        params[key.strip()] = value.strip()
    return params


def _list_schemes(as_json: bool) -> None:
    from fdtools.splits import available_schemes

    schemes = available_schemes()
    if as_json:
        print_json([
            {
                "name": s.name,
                "description": s.description,
                "seeded": s.seeded,
                "parameters": [{"name": p.name, "kind": p.kind, "default": p.default, "help": p.help, "choices": p.choices} for p in s.parameters],
            }
            for s in schemes
        ])
        return
    table = Table(show_header=True, header_style="bold", box=None)
    table.add_column("scheme")
    table.add_column("description")
    for s in schemes:
        table.add_row(s.name, s.description)
    out_console.print(table)


def _pick_dataset(store: Any, dataset: str | None) -> Any:
    names = store.datasets
    if dataset is None:
        if len(names) != 1:
            fail(f"{store.path} holds {len(names)} datasets ({', '.join(names) or 'none'}); choose one with --dataset")
        dataset = names[0]
    if dataset not in names:
        fail(f"{store.path} has no dataset {dataset!r} (datasets: {', '.join(names) or 'none'})")
    return store[dataset]


def _summary(ds: Any, result: Any) -> dict[str, dict[str, Any]]:
    """Per split: members, windows, subjects and hours, from the sequence table."""
    from fdtools.splits import member_frame_range, parse_member

    table = ds.table.set_index("name")
    out: dict[str, dict[str, Any]] = {}
    for split, members in result.splits.items():
        subjects: set[str] = set()
        seconds = 0.0
        windows = 0
        for entry in members:
            member = parse_member(entry)
            row = table.loc[member.name]
            fps, n_frames = float(row["fps"]), int(row["frame_count"])
            f0, f1 = member_frame_range(member, fps, n_frames)
            seconds += (f1 - f0) / fps if fps > 0 else 0.0
            windows += member.is_window
            subjects.add(str(row["subject"]))
        out[split] = {"members": len(members), "windows": windows, "subjects": len(subjects), "hours": seconds / 3600}
    return out


def split(
    store: Optional[Path] = typer.Argument(None, help="Store directory (opened read-write)."),
    scheme: Optional[str] = typer.Option(None, "--scheme", "-s", help="Split scheme (see --list)."),
    dataset: Optional[str] = typer.Option(None, "--dataset", "-d", help="Dataset in the store (may be left out when there is one)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, max=SEED_MAX, help="Seed of a seeded scheme (random, beat-take: default 0; beat-clip: default 42, the reference)."),
    ratios: Optional[str] = typer.Option(None, "--ratios", help="train,val,test fractions, e.g. 0.8,0.1,0.1 (random, beat-take)."),
    by: Optional[str] = typer.Option(None, "--by", help="Unit kept whole in one split: subject, sequence or take (random)."),
    strict: bool = typer.Option(
        False,
        "--strict",
        help="Fail when the scheme names members the dataset lacks or reports a problem (default: warn).",
    ),
    file: Optional[Path] = typer.Option(None, "--file", "-f", help="Split file (YAML/JSON, schemas/split-file-v1) for --scheme file."),
    param: list[str] = typer.Option([], "--param", "-p", help="Scheme parameter KEY=VALUE (lists comma-separated); repeatable."),
    name: Optional[str] = typer.Option(None, "--name", help="Store the split under this name (default: the scheme's, or the file's name)."),
    dry_run: bool = typer.Option(False, "--dry-run", help="Compute and report the split without writing it."),
    list_schemes: bool = typer.Option(False, "--list", help="List the split schemes and exit."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Write a reproducible train/val/test split of a dataset into the store (shown by `fdtools info`)."""
    if list_schemes:
        _list_schemes(as_json)
        return
    if store is None:
        fail("missing STORE (or use --list to see the schemes)")
    if scheme is None:
        if file is None:
            fail("choose a split scheme with --scheme NAME (fdtools split --list shows them)")
        scheme = "file"

    import fdtools
    from fdtools.errors import FdtoolsDataWarning, FdtoolsError
    from fdtools.splits import get_scheme, split_dataset

    try:
        chosen = get_scheme(scheme)
        params: dict[str, Any] = _parse_params(param)
        accepted = {p.name for p in chosen.parameters}
        for flag, key, value in (
            ("--ratios", "ratios", ratios),
            ("--by", "by", by),
            ("--file", "path", None if file is None else str(file)),
        ):
            if value is None:
                continue
            if key not in accepted:
                fail(f"scheme {chosen.name!r} takes no {flag}")
            params[key] = value
        if chosen.name == "file" and "path" not in params:
            fail("--scheme file needs --file F")
        if seed is not None and not chosen.seeded:
            fail(f"scheme {chosen.name!r} is a fixed protocol and takes no --seed")
        if name is not None and not name.replace("-", "").replace("_", "").replace(".", "").isalnum():
            fail(f"--name {name!r}: use letters, digits, '-', '_' and '.'")

        opened = fdtools.open_store(store, mode="r" if dry_run else "r+")
        try:
            ds = _pick_dataset(opened, dataset)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", FdtoolsDataWarning)
                result = split_dataset(ds, chosen, params=params, seed=seed, strict=strict, name=name, write=not dry_run)
            summary = _summary(ds, result)
        finally:
            close = getattr(opened, "close", None)
            if close is not None:
                close()
    except FdtoolsError as err:
        fail(escape(str(err)))  # messages quote names, never markup
        return
    for warning in caught:
        if issubclass(warning.category, FdtoolsDataWarning):
            err_console.print(f"[yellow]warning:[/yellow] {escape(str(warning.message))}", highlight=False, soft_wrap=True)
        else:
            warnings.warn_explicit(warning.message, warning.category, warning.filename, warning.lineno)
    if result.missing and not as_json:
        err_console.print("the complete lists of missing members: rerun with --json (key \"missing\")", highlight=False)

    stored_as = result.notes["stored_as"]
    if as_json:
        print_json({
            "store": str(store),
            "dataset": ds.name,
            "scheme": result.scheme,
            "stored_as": stored_as,
            "written": not dry_run,
            "seed": result.seed,
            "params": result.params,
            "counts": result.counts(),
            "summary": summary,
            "missing": result.missing,
            "problems": result.problems,
            "unassigned": len(result.unassigned),
            "splits": result.splits,
        })
        return
    verb = "would write (dry run)" if dry_run else "wrote"
    seed_text = f", seed {result.seed}" if result.seed is not None else ""
    out_console.print(f"{ds.name}: {verb} split {stored_as!r} (scheme {result.scheme}{seed_text})", highlight=False)
    table = Table(header_style="bold")
    for column in ("split", "members", "windows", "subjects", "hours"):
        table.add_column(column, justify="left" if column == "split" else "right")
    for split_name, info in summary.items():
        table.add_row(split_name, str(info["members"]), str(info["windows"]), str(info["subjects"]), f"{info['hours']:.3f}")
    out_console.print(table)
    if result.unassigned:
        out_console.print(f"{len(result.unassigned)} sequence(s) of {ds.name} are in no split of this scheme")


def register(app: typer.Typer) -> None:
    app.command("split")(split)
