"""The embedded default job runs end to end (shortened to one epoch)."""

from __future__ import annotations

import json

from typer.testing import CliRunner

import fdtools
from fdtools.cli import app


def test_demo_runs_every_step(tmp_path):
    out = tmp_path / "demo"
    result = CliRunner().invoke(app, ["demo", "--out", str(out), "--epochs", "1", "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout[result.stdout.index("{"):])
    assert summary["valid"] is True
    store = fdtools.open_store(out / "store.zarr")
    assert store.datasets == ["biwi", "beat"]
    assert all(store[name].splits for name in store.datasets)
    for name, run in summary["runs"].items():
        assert (out / "runs" / name / "best.pt").is_file()
        metric = run["metric"]
        assert run[f"{metric}_ddim20"] > 0 and run["test_sequences"] > 0
    # the BEAT model's predictions were retargeted to the demo rig and exported to every format
    exports = summary["export"]["exports"]
    assert {key.split(":")[1] for key in exports} >= {"gltf", "glb", "usd", "maya", "maya-csv", "npy", "livelink", "obj", "ply"}
    assert summary["export"]["source_store"] == str(out / "export" / "predictions.zarr")
    # a second run reuses the data steps instead of redoing them
    from fdtools.demo import run_demo

    messages: list[str] = []
    run_demo(out, train=False, log=messages.append)
    assert messages and not any(m.startswith(("synth", "ingest", "split")) for m in messages)
