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
    # a second run reuses the data steps instead of redoing them
    from fdtools.demo import run_demo

    messages: list[str] = []
    run_demo(out, train=False, log=messages.append)
    assert messages and not any(m.startswith(("synth", "ingest", "split")) for m in messages)

    # a re-run with more epochs resumes training from last.pt instead of starting over
    from fdtools.train.checkpoint import LAST, load_checkpoint

    run_dir = out / "runs" / "beat-demo"
    first_lines = (run_dir / "metrics.jsonl").read_text().splitlines()
    first_step = load_checkpoint(run_dir / LAST)["global_step"]
    messages.clear()
    run_demo(out, pipelines=("beat-demo",), epochs=2, log=messages.append)
    lines = (run_dir / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(line)["epoch"] for line in lines] == [0, 1]
    assert lines[0] == first_lines[0]  # epoch 0 was not retrained (a fresh run rewrites its timing)
    last = load_checkpoint(run_dir / LAST)
    assert last["epoch"] == 1 and last["global_step"] == 2 * first_step
    assert not any(m.startswith(("synth", "ingest", "split")) for m in messages)
