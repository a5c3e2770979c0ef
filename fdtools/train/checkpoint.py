"""Run-directory checkpoints: atomic writes, ``weights_only`` loading, everything sampling needs.

A checkpoint is a plain dict of JSON-able values and tensors (loadable with
``torch.load(weights_only=True)``, so a checkpoint file cannot execute code):

``format``/``version``, ``epoch``, ``global_step``, ``best`` ({"metric", "value", "epoch"}),
``pipeline`` (the fully resolved pipeline as a dict), ``model_config``, ``scheduler`` (the diffusion
config), ``encoder`` ({"spec", "options", "signature"}), ``data`` (store path and fingerprint,
dataset name and fingerprint, kind, fps, units, channel names, topology id, training subjects and
their templates, split), ``model`` (state dict; a fully frozen pretrained encoder is left out and
reloaded from its source), ``optimizer``, ``rng`` (torch CPU and diffusion-generator states).

Run directory layout: ``RUN/last.pt``, ``RUN/best.pt``, ``RUN/metrics.jsonl``, ``RUN/pipeline.json``.
A folder written by ``fdtools export-run`` (:mod:`fdtools.train.export`) loads to the same dict.

A run trained with a local encoder folder names it by the content hash of its weights: when the
folder has moved, :func:`load_checkpoint` finds it again among ``encoder_dirs`` and the folders in
``$FDTOOLS_ENCODER_PATH`` (``os.pathsep``-separated; each a weights folder or a folder of them).
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import torch

from fdtools.errors import ConfigError, FormatError, SourceNotFoundError

CHECKPOINT_FORMAT = "fdtools-checkpoint"
CHECKPOINT_VERSION = 1
LAST = "last.pt"
BEST = "best.pt"
METRICS = "metrics.jsonl"
PIPELINE = "pipeline.json"
ENCODER_PATH_ENV = "FDTOOLS_ENCODER_PATH"


def atomic_torch_save(obj: Any, path: str | Path) -> None:
    """torch.save to a temporary file in the same folder, then os.replace (never a half-written file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            torch.save(obj, handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    with os.fdopen(fd, "w") as handle:
        handle.write(text)
    os.replace(tmp, path)


def load_checkpoint(path: str | Path, mmap: bool = False, encoder_dirs: list[str | Path] | None = None) -> dict[str, Any]:
    """Load a checkpoint safely (weights_only=True), or an exported run folder (safetensors + JSON);
    FormatError naming the file on any problem. A moved local encoder folder is found again (see the
    module docstring) and the returned ``encoder["spec"]`` points at it."""
    from fdtools.train.export import is_export, load_export

    path = Path(path)
    if is_export(path):
        ckpt = load_export(path)
        relocate_encoder(ckpt, path, encoder_dirs)
        return ckpt
    if not path.is_file():
        raise SourceNotFoundError(f"{path}: checkpoint not found")
    try:
        # mmap: tensors stay in the file's pages until used (sampling never touches the optimizer state)
        ckpt = torch.load(path, map_location="cpu", weights_only=True, mmap=mmap)
    except Exception as err:  # pickle errors, truncated files, disallowed globals
        raise FormatError(path, f"not a loadable fdtools checkpoint ({type(err).__name__}: {err})") from err
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        raise FormatError(path, "not an fdtools checkpoint (missing format marker)")
    if int(ckpt.get("version", 0)) > CHECKPOINT_VERSION:
        raise FormatError(path, f"checkpoint version {ckpt.get('version')} is newer than this fdtools ({CHECKPOINT_VERSION})")
    relocate_encoder(ckpt, path, encoder_dirs)
    return ckpt


def relocate_encoder(ckpt: dict[str, Any], where: Path, encoder_dirs: list[str | Path] | None = None) -> None:
    """Point ``ckpt["encoder"]["spec"]`` at the folder holding the run's local encoder weights."""
    from fdtools.audio.encoders import SHA256_PREFIX, locate_weights, weights_digest

    encoder = ckpt.get("encoder") or {}
    digest = str((encoder.get("signature") or {}).get("weights", ""))
    if not digest.startswith(SHA256_PREFIX):
        return  # no weights, or a hub id: nothing local to find
    family, _, source = str(encoder.get("spec", "")).partition(":")
    if source and Path(source).expanduser().is_dir() and weights_digest(source) == digest:
        return
    searched = [*(encoder_dirs or []), *filter(None, os.environ.get(ENCODER_PATH_ENV, "").split(os.pathsep))]
    found = locate_weights(digest, searched)
    if found is None:
        raise ConfigError(f"{where}: the run's {family} encoder weights ({digest[:23]}...) are not at {source!r} "
                          f"and not in {', '.join(map(str, searched)) or 'any other folder given'}; "
                          f"set {ENCODER_PATH_ENV} to the folder holding them")
    encoder["spec"] = f"{family}:{found}"


def find_checkpoint(run_dir: str | Path, which: str = "best") -> Path:
    """``RUN/best.pt`` or ``RUN/last.pt`` (``which`` may also be a file path; RUN may name a bundled model,
    :func:`fdtools.models.resolve_run`); an exported run folder
    (``fdtools export-run``) is its own single checkpoint: its ``model.safetensors`` (whose hash is the
    run's identity in provenance records), which load_checkpoint reads with the folder's config.json."""
    from fdtools.models import resolve_run
    from fdtools.train.export import WEIGHTS, is_export

    candidate = Path(which)
    if candidate.suffix == ".pt" and candidate.is_file():
        return candidate
    run_dir = resolve_run(run_dir)  # a bundled model's name (an existing path always wins)
    if is_export(run_dir):
        return run_dir / WEIGHTS if run_dir.is_dir() else run_dir
    if which not in ("best", "last"):
        raise SourceNotFoundError(f"{which}: expected 'best', 'last' or a checkpoint file")
    path = run_dir / (BEST if which == "best" else LAST)
    if not path.is_file() and which == "best" and (run_dir / LAST).is_file():
        path = run_dir / LAST
    if not path.is_file() and not run_dir.exists():
        from fdtools.models import bundled_model_names

        raise SourceNotFoundError(f"{run_dir}: no such run folder, nor a bundled model (bundled: {', '.join(bundled_model_names()) or 'none'})")
    if not path.is_file():
        raise SourceNotFoundError(f"{run_dir}: no checkpoint ({BEST} / {LAST}); is this a training run directory?")
    return path


def append_metrics(run_dir: str | Path, record: dict[str, Any]) -> None:
    with open(Path(run_dir) / METRICS, "a") as handle:
        handle.write(json.dumps(record, sort_keys=True) + "\n")
        handle.flush()


def read_metrics(run_dir: str | Path) -> list[dict[str, Any]]:
    """The records of ``RUN/metrics.jsonl``; a torn last line (a run killed mid-write) is left out."""
    path = Path(run_dir) / METRICS
    if not path.is_file():
        return []
    lines = [(number, line) for number, line in enumerate(path.read_text(errors="replace").splitlines(), start=1) if line.strip()]
    records = []
    for i, (number, line) in enumerate(lines):
        try:
            record = json.loads(line)
        except ValueError:
            if i == len(lines) - 1:
                break  # torn by an interrupted write; the resumed run rewrites that epoch
            raise FormatError(path, f"line {number} is not a JSON record") from None
        if not isinstance(record, dict):
            raise FormatError(path, f"line {number} is not a JSON object")
        records.append(record)
    return records


def truncate_metrics(run_dir: str | Path, last_epoch: int) -> None:
    """Drop records past ``last_epoch`` (a resumed run rewrites the epochs it repeats)."""
    records = [r for r in read_metrics(run_dir) if int(r.get("epoch", -1)) <= last_epoch]
    atomic_write_text(Path(run_dir) / METRICS, "".join(json.dumps(r, sort_keys=True) + "\n" for r in records))
