"""The built wheel carries the schemas and bundled pipelines, and an install reads them from itself."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
BUNDLED = {"schemas": "*.schema.json", "pipelines": "*.yaml"}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dist")
    # no build isolation: the test needs no network (setuptools comes from the running environment)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--quiet", "--wheel-dir", str(out), str(REPO_ROOT)],
                   check=True, cwd=out, capture_output=True)
    (built,) = out.glob("fdtools-*.whl")
    return built


def test_wheel_contains_every_schema_and_pipeline(wheel):
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
        for folder, pattern in BUNDLED.items():
            sources = sorted((REPO_ROOT / folder).glob(pattern))
            assert sources, f"no {pattern} in {folder}/"
            for source in sources:
                member = f"fdtools/{folder}/{source.name}"
                assert member in names, f"{member} missing from {wheel.name}"
                assert archive.read(member) == source.read_bytes(), f"{member} differs from {folder}/{source.name}"
        assert "fdtools/py.typed" in names
        entry_points = archive.read(next(n for n in names if n.endswith(".dist-info/entry_points.txt"))).decode()
        assert "fdtools = fdtools.cli:main" in entry_points


def test_installed_wheel_reads_its_own_resources(wheel, tmp_path):
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "--quiet", "--target", str(target), str(wheel)],
                   check=True, capture_output=True)
    probe = (
        "import json, fdtools\n"
        "from fdtools._resources import SCHEMA_DIR, PIPELINE_DIR, load_schema\n"
        "from fdtools.pipeline import bundled_pipelines, load_pipeline\n"
        "print(json.dumps({'package': fdtools.__file__, 'schemas': str(SCHEMA_DIR), 'pipelines': str(PIPELINE_DIR),\n"
        "  'bundled': bundled_pipelines(), 'demo': load_pipeline('biwi-demo').name, 'title': load_schema('store-v1').get('title')}))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(target)}
    run = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    found = json.loads(run.stdout)
    assert Path(found["package"]).is_relative_to(target)
    assert Path(found["schemas"]) == target / "fdtools" / "schemas"
    assert Path(found["pipelines"]) == target / "fdtools" / "pipelines"
    assert found["bundled"] == sorted(p.stem for p in (REPO_ROOT / "pipelines").glob("*.yaml"))
    assert found["demo"] == "biwi-demo"
    assert found["title"] == json.loads((REPO_ROOT / "schemas" / "store-v1.schema.json").read_text()).get("title")
