"""``fdtools features STORE --encoder SPEC``: cache frozen speech-encoder features in the store."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from fdtools.cli._common import out_console, print_json, progress
from fdtools.cli.ingest import Executor


def features_command(
    store: str = typer.Argument(..., help="Store to add the feature cache to (written in place; a path or a file:// URL)."),
    encoder: str = typer.Option("logmel", "--encoder", "-e", help="logmel | hubert[:<hub id or dir>] | wav2vec2[:<hub id or dir>]."),
    dataset: Optional[list[str]] = typer.Option(None, "--dataset", "-d", help="Dataset(s) to encode (default: all)."),
    option: Optional[list[str]] = typer.Option(None, "--option", help="Encoder option KEY=VALUE (e.g. dim=64); repeatable."),
    key: Optional[str] = typer.Option(None, "--key", help="Feature key (default: derived from the encoder)."),
    device: str = typer.Option("cpu", "--device", help="Device to run the encoder on (cpu, cuda)."),
    executor: Optional[Executor] = typer.Option(None, "--executor", help="local | processes | dask (default: local for one worker, processes for more, dask with --scheduler); workers encode on the CPU."),
    workers: int = typer.Option(1, "--workers", "-j", min=1, max=256, help="Encoder processes (the process pool, or the local Dask cluster's workers)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Address of a running Dask scheduler (tcp://host:8786); the store must be on a filesystem all its workers mount."),
    json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Encode every sequence once with a frozen encoder; training and sampling reuse the cache."""
    import yaml

    from fdtools.audio.encoders import get_encoder
    from fdtools.audio.features import compute_features, find_cached_features
    from fdtools.errors import ConfigError
    from fdtools.store import open_store

    options = {}
    for item in option or []:
        name, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"--option {item!r}: expected KEY=VALUE")
        options[name] = yaml.safe_load(value)
    if encoder.split(":")[0] in ("hubert", "wav2vec2"):
        options.setdefault("freeze", "all")  # freeze=paper caches the CNN output only (what its training reuses)
    from fdtools.audio.features import parallel_encoder
    from fdtools.ingest import local_path, resolve_executor

    run_on = resolve_executor(executor.value if executor else None, workers, scheduler)
    if run_on != "local" and device != "cpu":
        raise ConfigError(f"--device {device}: --executor {run_on} encodes on the workers' CPUs; use --executor local for a GPU")
    store = local_path(store, "STORE")
    if not store.exists():
        raise ConfigError(f"{store}: store not found")
    enc = get_encoder(encoder, **options).to(device)
    handle = open_store(store, mode="r+")
    names = list(dataset or handle.datasets)
    results = []
    with progress() as bar:
        for name in names:
            ds = handle[name]
            existing = find_cached_features(ds, enc.signature())
            if existing and key is None:
                results.append({"dataset": name, "key": existing, "cached": True})
                continue
            task = bar.add_task(f"{name}: {encoder}", total=len(ds.sequences))
            encode_all = None if run_on == "local" else parallel_encoder(str(store), name, encoder, options, executor=run_on, workers=workers, scheduler=scheduler)
            written = compute_features(ds, enc, key=key, on_sequence=lambda _n: bar.advance(task), encode_all=encode_all)
            results.append({"dataset": name, "key": written, "cached": False, "sequences": len(ds.sequences)})
    if json_out:
        print_json({"store": str(store), "encoder": enc.spec, "signature": enc.signature(), "results": results})
        return
    for r in results:
        out_console.print(f"{r['dataset']}: features {r['key']} " + ("(already cached)" if r["cached"] else f"written for {r['sequences']} sequences"), highlight=False)


def register(app: typer.Typer) -> None:
    app.command("features", no_args_is_help=True)(features_command)
