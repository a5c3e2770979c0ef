"""Portable, publishable runs: ``fdtools export-run RUN --out DIR``.

An exported folder holds what sampling needs and nothing tied to the training machine:

``model.safetensors``
    the model's weights (the state dict of the checkpoint; safetensors cannot execute code);
``config.json``
    everything else the checkpoint carries for sampling: model config, diffusion schedule, encoder
    (spec, options and signature: hub id + revision, or a content hash of local weights), the
    normalisation statistics, channel names, topology id, training subjects and their templates,
    regions, the split and the store's fingerprint. Arrays are ``{"__tensor__": {dtype, shape, data}}``;
``README.md``
    a short model card.

:func:`fdtools.train.checkpoint.load_checkpoint` turns the folder back into the checkpoint dict
``load_run`` expects (without the optimizer and RNG states, which only resuming needs).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections import OrderedDict
from pathlib import Path
from typing import Any

import torch

from fdtools.errors import FdtoolsError, FormatError, SourceNotFoundError, StoreError
from fdtools.untrusted.documents import parse_json

EXPORT_FORMAT = "fdtools-export"
EXPORT_VERSION = 1
CONFIG = "config.json"
WEIGHTS = "model.safetensors"
CARD = "README.md"
TENSOR_KEY = "__tensor__"
# resuming needs these; sampling does not, and they are most of a checkpoint's size
TRAINING_ONLY = ("optimizer", "rng")


def is_export(path: str | Path) -> bool:
    """True for an exported run folder (or its config.json or model.safetensors)."""
    path = Path(path)
    folder = path.parent if path.name in (CONFIG, WEIGHTS) and path.is_file() else path
    config = folder / CONFIG
    if not (config.is_file() and (folder / WEIGHTS).is_file()):
        return False
    try:
        document = parse_json(config.read_text(), config)
    except (OSError, ValueError):  # FormatError is a ValueError
        return False
    return isinstance(document, dict) and document.get("format") == EXPORT_FORMAT


def _encode(value: Any) -> Any:
    if isinstance(value, torch.Tensor):
        tensor = value.detach().cpu()
        return {TENSOR_KEY: {"dtype": str(tensor.dtype).removeprefix("torch."), "shape": list(tensor.shape), "data": tensor.reshape(-1).tolist()}}
    if isinstance(value, dict):
        return {str(k): _encode(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_encode(v) for v in value]
    return value


def _decode(value: Any, where: Path) -> Any:
    if isinstance(value, dict):
        if set(value) == {TENSOR_KEY}:
            spec = value[TENSOR_KEY]
            dtype = getattr(torch, str(spec.get("dtype")), None)
            if not isinstance(dtype, torch.dtype):
                raise FormatError(where, f"unknown tensor dtype {spec.get('dtype')!r}")
            try:
                return torch.tensor(spec["data"], dtype=dtype).reshape(spec["shape"])
            except (KeyError, RuntimeError, TypeError, ValueError) as err:
                raise FormatError(where, f"bad tensor entry ({err})") from err
        return {k: _decode(v, where) for k, v in value.items()}
    if isinstance(value, list):
        return [_decode(v, where) for v in value]
    return value


def portable_encoder(encoder: dict[str, Any]) -> dict[str, Any]:
    """The checkpoint's encoder entry without the trainer's local path: a local folder is kept by
    its name only (its content hash in the signature finds it again, see load_checkpoint)."""
    encoder = dict(encoder)
    family, _, source = str(encoder.get("spec", "")).partition(":")
    if source and str(encoder.get("signature", {}).get("weights", "")).startswith("sha256-"):
        encoder["spec"] = f"{family}:{Path(source).name}"
    return encoder


def model_card(config: dict[str, Any]) -> str:
    data, enc, best = config["data"], config["encoder"], config.get("best") or {}
    shape = f"{data.get('n_vertices')} vertices (topology `{data.get('topology_id')}`)" if data.get("kind") == "vertex" else \
        f"{data.get('n_channels')} rig channels"
    weights = enc.get("signature", {}).get("weights") or "none (trained with the run)"
    best_text = f"{best.get('metric')} {best['value']:.5f} at epoch {int(best['epoch']) + 1}" if best.get("value") is not None else "n/a"
    return "\n".join([
        f"# {config['pipeline'].get('name', 'fdtools run')}: FaceDiffuser ({data.get('kind')} data)",
        "",
        f"{config['pipeline'].get('description', '')}".strip(),
        "",
        f"- dataset: `{data.get('dataset')}` (fingerprint `{data.get('dataset_fingerprint')}`), split `{data.get('split', {}).get('scheme')}`, "
        f"training subjects {', '.join(data.get('train_subjects', []))}",
        f"- output: {shape} at {data.get('fps')} fps, units: {data.get('units')}",
        f"- audio encoder: `{enc.get('spec')}` (weights `{weights}`)",
        f"- diffusion: {config['scheduler'].get('num_train_timesteps')} steps, {config['scheduler'].get('beta_schedule')} schedule, "
        f"predicts `{config['scheduler'].get('prediction_type')}`",
        f"- trained {config.get('epoch', 0) + 1} epochs ({config.get('global_step')} steps) with fdtools {config.get('fdtools_version')}; best {best_text}",
        "",
        "## Use",
        "",
        "```python",
        "from fdtools.sample import load_run, generate",
        "run = load_run('THIS_FOLDER')",
        "```",
        "",
        "Files: `model.safetensors` (weights), `config.json` (everything else sampling needs). A local audio "
        "encoder is found again by the content hash of its weights: set `FDTOOLS_ENCODER_PATH` to the folder holding it.",
        "The weights inherit the terms of the data they were trained on.",
        "",
    ])


def _training_faces(data: dict[str, Any]) -> Any:
    """The mesh faces of the training dataset, when its store is still reachable (else None)."""
    from fdtools.store import open_store

    try:
        faces = open_store(data["store_path"])[data["dataset"]].faces
    except (FdtoolsError, KeyError, OSError):
        return None
    return None if faces is None else faces.astype("int64")


def export_run(run_dir: str | Path, out: str | Path, which: str = "best") -> dict[str, Any]:
    """Write the exported folder ``out`` from run ``run_dir``'s ``which`` checkpoint; returns a summary."""
    from safetensors.torch import save_file

    from fdtools.train.checkpoint import find_checkpoint, load_checkpoint

    source = find_checkpoint(run_dir, which)
    if is_export(source):
        raise StoreError(f"{run_dir}: already an exported run")
    ckpt = load_checkpoint(source)
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise StoreError(f"{out}: exists and is not empty; choose a new --out folder")
    weights = OrderedDict((k, v.detach().cpu().contiguous().clone()) for k, v in ckpt["model"].items())
    config = {k: v for k, v in ckpt.items() if k not in ("model", *TRAINING_ONLY)}
    config["format"], config["version"], config["checkpoint_version"] = EXPORT_FORMAT, EXPORT_VERSION, ckpt.get("version")
    config["exported_from"] = source.name
    config["encoder"] = portable_encoder(ckpt["encoder"])
    config["pipeline"] = {**config["pipeline"], "audio": {**config["pipeline"].get("audio", {}), "encoder": config["encoder"]["spec"]}}
    config["pipeline"].pop("source", None)  # the trainer's pipeline path
    config["data"] = dict(config["data"])
    if config["data"].get("kind") == "vertex" and config["data"].get("faces") is None:
        faces = _training_faces(config["data"])  # so the export renders without the training store
        if faces is not None:
            config["data"]["faces"] = torch.from_numpy(faces)
    config["data"]["store_path"] = Path(str(config["data"].get("store_path", ""))).name
    config["weights"] = list(weights)
    if "target_mean" in weights:  # the normalisation statistics, readable (sampling reads them from the weights)
        config["normalization"] = {"mean": weights["target_mean"].tolist(), "std": weights["target_std"].tolist()}
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    try:
        save_file(weights, str(partial / WEIGHTS), metadata={"format": EXPORT_FORMAT, "fdtools_version": str(ckpt.get("fdtools_version"))})
        (partial / CONFIG).write_text(json.dumps(_encode(config), indent=1) + "\n")
        (partial / CARD).write_text(model_card(config))
        umask = os.umask(0)
        os.umask(umask)
        for path in (partial / WEIGHTS, partial / CONFIG, partial / CARD):
            path.chmod(0o666 & ~umask)  # a publishable folder: readable like any other file the user writes
        partial.chmod(0o777 & ~umask)
        if out.exists():
            out.rmdir()
        os.replace(partial, out)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return {"run": str(run_dir), "checkpoint": source.name, "out": str(out), "files": [WEIGHTS, CONFIG, CARD],
            "parameters": int(sum(t.numel() for t in weights.values())), "bytes": sum((out / f).stat().st_size for f in (WEIGHTS, CONFIG, CARD))}


def load_export(folder: str | Path) -> dict[str, Any]:
    """The checkpoint dict of an exported folder (no optimizer/RNG state): weights from safetensors."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    folder = Path(folder)
    folder = folder.parent if folder.name in (CONFIG, WEIGHTS) and folder.is_file() else folder
    config_path, weights_path = folder / CONFIG, folder / WEIGHTS
    for path in (config_path, weights_path):
        if not path.is_file():
            raise SourceNotFoundError(f"{path}: missing from the exported run")
    try:
        config = parse_json(config_path.read_text(), config_path)
    except (OSError, UnicodeDecodeError) as err:
        raise FormatError(config_path, f"unreadable ({err})") from err
    if not isinstance(config, dict) or config.get("format") != EXPORT_FORMAT:
        raise FormatError(config_path, "not an fdtools exported run (missing format marker)")
    if int(config.get("version", 0)) > EXPORT_VERSION:
        raise FormatError(config_path, f"export version {config.get('version')} is newer than this fdtools ({EXPORT_VERSION})")
    try:
        tensors = load_file(str(weights_path))
    except (SafetensorError, OSError, ValueError) as err:
        raise FormatError(weights_path, f"not a readable safetensors file ({err})") from err
    order = config.get("weights") or list(tensors)
    if set(order) != set(tensors):
        raise FormatError(weights_path, f"weights do not match {CONFIG} (missing: {sorted(set(order) - set(tensors))[:3]}, "
                                        f"unexpected: {sorted(set(tensors) - set(order))[:3]})")
    ckpt = _decode({k: v for k, v in config.items() if k not in ("weights", "normalization", "checkpoint_version", "exported_from")}, config_path)
    from fdtools.train.checkpoint import CHECKPOINT_FORMAT

    ckpt["format"], ckpt["version"] = CHECKPOINT_FORMAT, int(config.get("checkpoint_version") or 1)
    ckpt["model"] = OrderedDict((k, tensors[k]) for k in order)
    return ckpt
