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
        # the evaluation report, both controls and the plots (issue 16 item 3)
        assert run[f"{metric}_mismatched_audio_ddim20"] > 0
        assert any(k.endswith("_baseline") and "mean" in k for k in run)
        assert (out / "runs" / name / "evaluation" / "ddim20" / "metrics.json").is_file()
        assert run["plots_ddim20"] and all((out / "runs" / name / "evaluation" / "ddim20" / p).is_file() for p in ("metrics.md", "per_sequence.csv"))
    printed = result.output.replace("\n", "")  # the console may fold long paths
    assert "| method |" in result.output and "curves.png" in printed  # the demo prints the table and the plot paths
    # a second run reuses the data steps instead of redoing them
    from fdtools.demo import run_demo

    messages: list[str] = []
    run_demo(out, train=False, log=messages.append)
    assert messages and not any(m.startswith(("synth", "ingest", "split")) for m in messages)
