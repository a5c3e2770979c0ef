"""Models bundled with fdtools, accepted wherever a RUN is (``fdtools sample facegood-starter ...``).

Each bundled model is an exported run folder (``fdtools export-run``: ``model.safetensors``,
``config.json``, ``README.md`` model card) inside this package, named by its folder. A RUN argument
is resolved by :func:`resolve_run`: an existing path always wins (a local folder named
``facegood-starter`` is used instead of the bundled model), then a bundled model's name.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

BUNDLED_DIR = Path(__file__).resolve().parent
CARD = "README.md"


def _bundled_folders() -> dict[str, Path]:
    from fdtools.train.export import is_export

    return {p.name: p for p in sorted(BUNDLED_DIR.iterdir()) if p.is_dir() and is_export(p)}


def bundled_model_names() -> list[str]:
    return list(_bundled_folders())


def resolve_run(run: str | Path) -> Path:
    """``run`` as a path when it exists, else the folder of the bundled model of that name, else ``run`` unchanged."""
    path = Path(run)
    if path.exists():
        return path
    return _bundled_folders().get(str(run), path)


def describe_bundled() -> list[dict[str, Any]]:
    """Name, folder, size, dataset, channel count and the model card's first line of each bundled model."""
    from fdtools.train.export import CONFIG

    rows = []
    for name, folder in _bundled_folders().items():
        config = json.loads((folder / CONFIG).read_text())
        card = (folder / CARD).read_text(encoding="utf-8").splitlines() if (folder / CARD).is_file() else []
        summary = next((line.strip() for line in card if line.strip() and not line.startswith("#")), "")
        data = config.get("data", {})
        rows.append({"name": name, "path": str(folder), "bytes": sum(f.stat().st_size for f in folder.iterdir() if f.is_file()),
                     "dataset": data.get("dataset"), "kind": data.get("kind"), "channels": data.get("n_channels"),
                     "summary": summary})
    return rows


__all__ = ["BUNDLED_DIR", "bundled_model_names", "describe_bundled", "resolve_run"]
