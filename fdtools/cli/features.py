"""``fdtools features STORE --encoder SPEC``: cache frozen speech-encoder features in the store."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from fdtools.cli._common import out_console, print_json, progress


def features_command(
    store: Path = typer.Argument(..., exists=True, help="Store to add the feature cache to (written in place)."),
    encoder: str = typer.Option("logmel", "--encoder", "-e", help="logmel | hubert[:<hub id or dir>] | wav2vec2[:<hub id or dir>]."),
    dataset: Optional[list[str]] = typer.Option(None, "--dataset", "-d", help="Dataset(s) to encode (default: all)."),
    option: Optional[list[str]] = typer.Option(None, "--option", help="Encoder option KEY=VALUE (e.g. dim=64); repeatable."),
    key: Optional[str] = typer.Option(None, "--key", help="Feature key (default: derived from the encoder)."),
    device: str = typer.Option("cpu", "--device", help="Device to run the encoder on (cpu, cuda)."),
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
            written = compute_features(ds, enc, key=key, on_sequence=lambda _n: bar.advance(task))
            results.append({"dataset": name, "key": written, "cached": False, "sequences": len(ds.sequences)})
    if json_out:
        print_json({"store": str(store), "encoder": enc.spec, "signature": enc.signature(), "results": results})
        return
    for r in results:
        out_console.print(f"{r['dataset']}: features {r['key']} " + ("(already cached)" if r["cached"] else f"written for {r['sequences']} sequences"), highlight=False)


def register(app: typer.Typer) -> None:
    app.command("features", no_args_is_help=True)(features_command)
