"""Atomic JSON file updates (zarr.json metadata and journals): write a temp file, fsync, rename."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np


def to_jsonable(value: Any) -> Any:
    """Convert numpy scalars/arrays and tuples inside ``value`` to plain JSON types."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def write_json_atomic(path: Path, document: Any) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as fh:
        json.dump(document, fh, indent=2)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def read_json(path: Path) -> dict:
    """A store metadata file as a dict; StoreError naming it when missing, unreadable or corrupt."""
    from fdtools.errors import StoreError

    from fdtools.errors import FormatError
    from fdtools.untrusted.documents import parse_json

    try:
        doc = parse_json(Path(path).read_text(), path)
    except FileNotFoundError:
        raise StoreError(f"{path}: store metadata file missing") from None
    except FormatError as err:
        raise StoreError(f"{path}: corrupt store metadata ({err.problem})") from None
    except (OSError, UnicodeDecodeError) as err:
        raise StoreError(f"{path}: corrupt store metadata ({type(err).__name__}: {err})") from None
    if not isinstance(doc, dict):
        raise StoreError(f"{path}: corrupt store metadata (not a JSON object)")
    return doc


def update_zarr_attrs(group_dir: Path, key: str, update: Callable[[dict], dict]) -> dict:
    """Atomically replace ``attributes[key]`` of the zarr v3 node at ``group_dir`` with ``update(old)``."""
    meta_path = Path(group_dir) / "zarr.json"
    meta = read_json(meta_path)
    attrs = meta.setdefault("attributes", {})
    attrs[key] = to_jsonable(update(dict(attrs.get(key, {}))))
    write_json_atomic(meta_path, meta)
    return attrs[key]
