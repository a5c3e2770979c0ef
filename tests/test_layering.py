"""The package's import layering: every ``fdtools`` import points to the same or a lower layer.

Parsed with ``ast`` (nothing is imported), function-level imports included, so a lazy import that climbs
fails as well. Packages in one layer may import each other; a new top-level package or module must be
placed in ``LAYERS`` before this passes.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "fdtools"

# bottom to top; "" is the package root (fdtools/__init__.py, the public entry points)
LAYERS: list[set[str]] = [
    {"errors", "_version", "_resources", "records", "finite", "outputs", "untrusted"},  # no fdtools imports but each other
    {"contrib"},  # scripts run inside other tools (Blender): they import no fdtools module
    {"store"},  # the store takes records, never the readers, the pipeline or the trainer
    {"_dask"},  # the optional dask.distributed executor's plumbing; the ingest driver lives in ingest
    {"audio", "rigs", "metrics", "diffusion"},
    {"model", "formats"},
    {"synth", "ingest", "splits", "pipeline"},  # the pipeline describes training; it does not import it
    {"train", "models"},  # bundled models are exported runs that train.checkpoint resolves by name
    {"sample"},
    {"evaluate", "basis", "retarget"},  # a basis reads rig files through retarget, retarget solves through a basis
    {"render", "export"},
    {"view", "animate"},
    {"demo"},
    {"cli", ""},
]
LAYER_OF = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def top_level_names() -> set[str]:
    """The package's top-level modules and subpackages (the root as "")."""
    names = {p.stem for p in PACKAGE.glob("*.py") if p.name != "__init__.py"}
    names |= {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}
    return names | {""}


def owner(path: Path) -> str:
    """The top-level name a source file belongs to."""
    rel = path.relative_to(PACKAGE).parts
    if rel == ("__init__.py",):
        return ""
    return rel[0].removesuffix(".py")


def root_reexports() -> dict[str, str]:
    """Names ``fdtools/__init__.py`` imports (eagerly or lazily) -> the module they come from."""
    tree = ast.parse((PACKAGE / "__init__.py").read_text())
    return {alias.name: node.module for node in ast.walk(tree)
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 for alias in node.names}


def imported_names(path: Path, reexports: dict[str, str]) -> list[tuple[int, str]]:
    """(line, top-level name) of every ``fdtools`` import in ``path``."""
    found: list[tuple[int, str]] = []
    names = top_level_names()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom) and node.level:
            raise AssertionError(f"{path}:{node.lineno}: relative import (fdtools imports absolutely)")
        if isinstance(node, ast.ImportFrom) and node.module == "fdtools":
            for alias in node.names:
                module = alias.name if alias.name in names else reexports.get(alias.name, "fdtools")
                found.append((node.lineno, module.removeprefix("fdtools").removeprefix(".").split(".")[0]))
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("fdtools."):
            found.append((node.lineno, node.module.split(".")[1]))
        elif isinstance(node, ast.Import):
            found += [(node.lineno, a.name.split(".")[1]) for a in node.names if a.name.startswith("fdtools.")]
    return found


def test_every_top_level_name_has_a_layer():
    names = top_level_names()
    assert not names - set(LAYER_OF), f"place these in LAYERS of {__file__}: {sorted(names - set(LAYER_OF))}"
    assert not set(LAYER_OF) - names, f"LAYERS names what fdtools no longer has: {sorted(set(LAYER_OF) - names)}"


def test_no_import_climbs_a_layer():
    reexports = root_reexports()
    climbing = []
    for path in sorted(PACKAGE.rglob("*.py")):
        here = owner(path)
        if here not in LAYER_OF:  # reported by test_every_top_level_name_has_a_layer
            continue
        for line, target in imported_names(path, reexports):
            if target != here and LAYER_OF.get(target, -1) > LAYER_OF[here]:
                climbing.append(f"{path.relative_to(PACKAGE.parent)}:{line}: {here or 'fdtools'} imports {target or 'fdtools'}")
    assert not climbing, "imports that climb a layer:\n" + "\n".join(climbing)


@pytest.mark.parametrize(("source", "forbidden"), [
    ("from fdtools.formats.base import SourceSequence\n", "formats"),
    ("def lazy():\n    from fdtools.train.config import TrainConfig\n", "train"),
])
def test_a_climbing_import_is_found(source, forbidden, tmp_path):
    """The parser sees top-level and function-level imports (the two the store and the pipeline had)."""
    path = tmp_path / "probe.py"
    path.write_text(source)
    targets = [t for _, t in imported_names(path, root_reexports())]
    assert targets == [forbidden] and LAYER_OF[forbidden] > LAYER_OF["store"]
