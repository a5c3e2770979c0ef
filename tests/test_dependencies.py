"""Dependencies earn their place: each declared one is imported by fdtools; optional parts name their extra."""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

import pytest

from fdtools.errors import ConfigError

REPO_ROOT = Path(__file__).resolve().parents[1]
IMPORT_NAMES = {"pyyaml": "yaml", "scikit-learn": "sklearn", "imageio-ffmpeg": "imageio_ffmpeg", "google-crc32c": "google_crc32c"}


def _requirement_name(requirement: str) -> str:
    return re.split(r"[<>=!~\[; ]", requirement, maxsplit=1)[0].strip().lower()


def _imported_modules(folder: Path) -> set[str]:
    found: set[str] = set()
    for path in folder.rglob("*.py"):
        for match in re.finditer(r"^\s*(?:from|import)\s+([A-Za-z_][A-Za-z0-9_]*)", path.read_text(), re.MULTILINE):
            found.add(match.group(1))
    return found


def test_every_declared_dependency_is_imported_by_the_package():
    project = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["project"]
    imported = _imported_modules(REPO_ROOT / "fdtools")
    extras = project["optional-dependencies"]
    declared = [*project["dependencies"], *extras["hf"], *extras["mesh"], *extras["h5"], *extras["solvers"]]
    unused = [r for r in declared if IMPORT_NAMES.get(_requirement_name(r), _requirement_name(r)) not in imported]
    assert not unused, f"declared but never imported by fdtools: {unused}"


def test_missing_transformers_names_the_extra(monkeypatch, tmp_path):
    from fdtools.audio.encoders import get_encoder

    monkeypatch.setitem(sys.modules, "transformers", None)  # import fails as if not installed
    with pytest.raises(ConfigError, match=r"fdtools\[hf\]"):
        get_encoder(f"hubert:{tmp_path}")


def test_missing_pymeshlab_names_the_extra(monkeypatch):
    import numpy as np

    from fdtools.formats.geodesic_regions import geodesic_distances

    monkeypatch.setitem(sys.modules, "pymeshlab", None)
    with pytest.raises(ConfigError, match=r"fdtools\[mesh\]"):
        geodesic_distances(np.zeros((3, 3)), np.array([[0, 1, 2]]), [0])
