"""Shared fixtures: the real files in ../shared/data (skipped cleanly when absent) and toy datasets."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


# `make test` runs the suite on every core (pytest-xdist, --dist loadgroup). A module's tests stay on one
# worker, so its module-scoped fixtures are built once; the tests on the session's trained demo share
# the group "trained_demo".
def pytest_configure(config) -> None:
    workers = os.environ.get("PYTEST_XDIST_WORKER_COUNT")
    if workers:  # each worker's torch takes its share of the cores: oversubscribed threads spin and slow every worker
        import torch

        torch.set_num_threads(max(1, (os.cpu_count() or 1) // int(workers)))


def pytest_collection_modifyitems(config, items) -> None:
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.module.__name__ if item.module else item.nodeid.split("::")[0]))
    # the trained demo's group is by far the longest (minutes): scheduled first, it does not finish last
    items.sort(key=lambda item: _group(item) != "trained_demo")


def _group(item) -> str:
    marker = item.get_closest_marker("xdist_group")
    return marker.args[0] if marker.args else marker.kwargs.get("name", "")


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
    (out / "demo-output.txt").write_text(result.output)  # what the demo printed (its log lines)
    return out, json.loads(result.stdout[result.stdout.index("{"):])
