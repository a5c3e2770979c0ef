"""``fdtools info``: a summary of a store (datasets, sizes, subjects, channels, splits)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from fdtools.store.reader import open_store


def disk_size(path: Path) -> int:
    """Bytes on disk of a store directory (or zip file)."""
    if path.is_file():
        return path.stat().st_size
    total = 0
    for dirpath, _, files in os.walk(path):
        total += sum(os.path.getsize(os.path.join(dirpath, f)) for f in files)
    return total


def store_summary(path: str | Path) -> dict[str, Any]:
    """A JSON-able summary of the store at ``path`` (a URL's size is not known: ``size_bytes`` None)."""
    from fdtools.store.reader import is_url

    remote = is_url(path)
    path = str(path) if remote else Path(path)
    with open_store(path) as store:
        datasets = []
        for ds in store:
            table = ds.table
            frame_seconds = float((table["frame_count"] / table["fps"]).sum())
            entry: dict[str, Any] = {
                "name": ds.name,
                "kind": ds.kind,
                "source_format": ds.attrs.get("source_format"),
                "fps": ds.fps,
                "fps_values": sorted({float(f) for f in table["fps"]}),
                "units": ds.units,
                "normalization": ds.normalization.get("recipe"),
                "sequences": len(ds),
                "frames": int(ds.attrs["n_frames"]),
                "duration_s": round(frame_seconds, 3),
                "audio_s": round(int(ds.attrs["n_samples"]) / 16000, 3),
                "subjects": ds.subjects,
                "channels": ds.n_channels,
                "skipped": len(ds.attrs.get("provenance", {}).get("skipped", [])),
                "splits": {scheme: info.get("counts", {}) for scheme, info in ds.attrs.get("splits", {}).items()},
                "features": {k: v.get("dim") for k, v in ds.attrs.get("features", {}).items()},
            }
            if ds.kind == "vertex":
                entry.update(vertices=ds.n_vertices, topology_id=ds.topology_id, faces=0 if ds.faces is None else len(ds.faces), regions={k: len(v) for k, v in ds.regions.items()})
            else:
                entry.update(channel_names=ds.channel_names, channel_groups={k: len(v) for k, v in ds.channel_groups.items()})
            datasets.append(entry)
        return {"path": str(path), "format_version": store.attrs.get("version"), "created": store.attrs.get("created"), "size_bytes": None if remote else disk_size(path), "datasets": datasets}
