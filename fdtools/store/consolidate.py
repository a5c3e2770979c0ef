"""Consolidated metadata for stores with many readers (``fdtools consolidate STORE``).

zarr v3 can copy every group's and array's metadata into the root ``zarr.json``, so a reader opens
the whole store with one request: what a store on object storage or behind HTTP wants. The layout
for many readers is *one writer, many readers*: the writer keeps its local copy, consolidates it,
and publishes it read-only; readers open the URL (:func:`fdtools.open_store`), which uses the
consolidated metadata when present.

Once a store is consolidated, every later metadata update made by fdtools (a new dataset, split
or feature cache) refreshes it under the store's metadata lock, so it never goes stale; local
readers ignore it and read each node's own ``zarr.json``.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import zarr

from fdtools.errors import StoreError


def is_consolidated(store: str | Path) -> bool:
    """True when the root ``zarr.json`` of a local store carries consolidated metadata."""
    try:
        return json.loads((Path(store) / "zarr.json").read_text()).get("consolidated_metadata") is not None
    except (OSError, ValueError):
        return False


def _consolidate_unlocked(store: Path) -> None:
    with warnings.catch_warnings():  # zarr notes that v3 consolidation is not in the spec yet; fdtools knows
        warnings.filterwarnings("ignore", message="Consolidated metadata is currently not part")
        zarr.consolidate_metadata(zarr.storage.LocalStore(str(store)), zarr_format=3)


def consolidate(store: str | Path) -> dict[str, int | str]:
    """Write consolidated metadata into the root of local store ``store``; returns a summary."""
    from fdtools.store._lock import metadata_lock
    from fdtools.store.reader import open_store

    store = Path(store)
    with open_store(store) as opened:  # a readable fdtools store, or a clear StoreError
        datasets = len(opened.datasets)
    if store.suffix == ".zip":
        raise StoreError(f"{store}: a packed store cannot be changed; consolidate the folder before `fdtools pack`")
    with metadata_lock(store):
        _consolidate_unlocked(store)
    nodes = len(json.loads((store / "zarr.json").read_text())["consolidated_metadata"]["metadata"])
    return {"store": str(store), "datasets": datasets, "nodes": nodes}


def refresh_consolidated(store: str | Path) -> None:
    """Re-consolidate ``store`` if it was consolidated (call with its metadata lock held)."""
    if is_consolidated(store):
        _consolidate_unlocked(Path(store))
