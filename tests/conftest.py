"""Shared fixtures: the real files in ../shared/data (skipped cleanly when absent) and toy datasets."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def shared_data_dir() -> Path:
    return Path(os.environ.get("FDTOOLS_SHARED_DATA", REPO_ROOT.parent / "shared" / "data"))


@pytest.fixture
def shared_data() -> Path:
    """The folder of real public files; tests using it skip when it is absent."""
    path = shared_data_dir()
    if not path.is_dir():
        pytest.skip(f"shared data folder {path} not present")
    return path


@pytest.fixture(scope="session")
def trained_demo(tmp_path_factory) -> tuple[Path, dict]:
    """The embedded default job, run once through the CLI at its own sizes (trained demo models)."""
    import json

    from typer.testing import CliRunner

    from fdtools.cli import app

    out = tmp_path_factory.mktemp("trained-demo") / "demo"
    result = CliRunner().invoke(app, ["demo", "--out", str(out), "--json"])
    assert result.exit_code == 0, result.output
    return out, json.loads(result.stdout[result.stdout.index("{"):])
