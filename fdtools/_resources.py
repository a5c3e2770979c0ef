"""Locations of the JSON Schemas and pipeline files at the repository root (schemas/, pipelines/).

fdtools is installed editable from its checkout (`make install`), so both folders sit beside the package.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
SCHEMA_DIR = REPO_ROOT / "schemas"
PIPELINE_DIR = REPO_ROOT / "pipelines"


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
