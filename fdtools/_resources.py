"""The JSON Schemas and bundled pipeline files, wherever fdtools is installed.

Their one source of truth is the repository root (``schemas/``, ``pipelines/``). A wheel carries them
inside the package as ``fdtools/schemas`` and ``fdtools/pipelines`` (mapped at build time by
setup.py), found through :mod:`importlib.resources`; a source checkout (editable install, or the
repository on ``PYTHONPATH``) has no such folders and reads the root ones.
"""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent


def bundled_dir(name: str) -> Path:
    """The folder ``name`` (``schemas`` or ``pipelines``): inside the installed package, else the checkout's."""
    packaged = resources.files("fdtools") / name
    if packaged.is_dir():
        return Path(str(packaged))  # wheels install unpacked, so the resource is a real folder
    return REPO_ROOT / name


SCHEMA_DIR = bundled_dir("schemas")
PIPELINE_DIR = bundled_dir("pipelines")


@lru_cache(maxsize=None)
def load_schema(name: str) -> dict:
    """Return the parsed JSON Schema ``schemas/<name>.schema.json``."""
    path = SCHEMA_DIR / f"{name}.schema.json"
    return json.loads(path.read_text())


def validate_against(name: str, document: object) -> list[str]:
    """Validate ``document`` against schema ``name``; return one message per violation."""
    import jsonschema

    validator = jsonschema.Draft202012Validator(load_schema(name))
    problems = []
    for err in sorted(validator.iter_errors(document), key=lambda e: list(e.absolute_path)):
        where = "/".join(str(p) for p in err.absolute_path) or "<root>"
        problems.append(f"{name} schema: {where}: {err.message}")
    return problems
