"""The embedded default job runs end to end."""

from __future__ import annotations

import pytest

import fdtools

pytestmark = pytest.mark.xdist_group("trained_demo")  # one worker builds the session's trained demo


def test_demo_runs_every_step(trained_demo):
    out, summary = trained_demo
    assert summary["valid"] is True
    assert set(summary["previews"]) == {"biwi", "beat"} and len(list((out / "previews").glob("*.mp4"))) == 2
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
    printed = (out / "demo-output.txt").read_text()
    assert "| method |" in printed and "curves.png" in printed.replace("\n", "")  # the table and the plot paths (folded lines joined)
    # the runs sampled their test audio (and the shared real speech, when present) into one animation store
    from fdtools.store.validate import validate_store

    predictions = out / "predictions.zarr"
    assert validate_store(predictions) == []
    animation = fdtools.open_store(predictions)
    assert sorted(animation.datasets) == ["beat", "biwi"]
    by_dataset = {v["dataset"]: v for k, v in summary["predictions"].items() if k != "store"}  # keyed by pipeline name
    for name in animation.datasets:
        ds = animation[name]
        assert by_dataset[name]["n_sequences"] == len(ds.sequences) > 0
        assert ds.row(ds.sequences[0])["notes"]["sampling"]["checkpoint_sha256"]
    # the BEAT model's predictions were retargeted to the demo rig and exported to every format
    exports = summary["export"]["exports"]
    assert {key.split(":")[1] for key in exports} >= {"gltf", "glb", "usd", "maya", "maya-csv", "npy", "livelink", "obj", "ply"}
    assert summary["export"]["source_store"] == str(out / "predictions.zarr")
    # a second run reuses the data steps instead of redoing them
    from fdtools.demo import run_demo

    messages: list[str] = []
    run_demo(out, train=False, log=messages.append)
    assert messages and not any(m.startswith(("synth", "ingest", "split")) for m in messages)



def test_demo_rerun_resumes_training(trained_demo, tmp_path):
    """A re-run with more epochs continues from last.pt (on a copy, so the shared demo stays as it is)."""
    import json
    import shutil

    from fdtools.demo import run_demo
    from fdtools.train.checkpoint import LAST, load_checkpoint

    out = tmp_path / "demo"
    shutil.copytree(trained_demo[0], out)
    run_dir = out / "runs" / "beat-demo"
    first_lines = (run_dir / "metrics.jsonl").read_text().splitlines()
    first = load_checkpoint(run_dir / LAST)
    epochs = int(first["epoch"]) + 1
    messages: list[str] = []
    run_demo(out, pipelines=("beat-demo",), epochs=epochs + 1, log=messages.append)
    lines = (run_dir / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(line)["epoch"] for line in lines] == list(range(epochs + 1))
    assert lines[:epochs] == first_lines  # earlier epochs were not retrained (a fresh run rewrites their timings)
    last = load_checkpoint(run_dir / LAST)
    assert last["epoch"] == epochs and last["global_step"] == first["global_step"] * (epochs + 1) // epochs
    assert not any(m.startswith(("synth", "ingest", "split")) for m in messages)


def test_demo_joint_trains_scores_and_samples_every_head(trained_demo, tmp_path):
    """`fdtools demo --joint` on a copy of the trained demo: the joint model's heads are scored next to the single runs."""
    import shutil

    from typer.testing import CliRunner

    from fdtools.cli import app
    from fdtools.demo import run_demo
    from fdtools.store import open_store
    from fdtools.synth.face_model import shared_data_dir

    out = tmp_path / "demo"
    shutil.copytree(trained_demo[0], out)
    messages: list[str] = []
    summary = run_demo(out, epochs=2, joint=True, log=messages.append)
    heads = summary["joint"]["heads"]
    assert sorted(heads) == ["beat", "biwi"] and (heads["biwi"]["metric"], heads["beat"]["metric"]) == ("LVE", "LBE")
    assert all(h["joint_over_single"] > 0 for h in heads.values())
    assert any(m.startswith("evaluate joint-demo head biwi: LVE") and "single-dataset run" in m for m in messages)
    shared = shared_data_dir()
    if shared is not None and (shared / "audio").is_dir():
        assert sorted(open_store(out / "predictions-joint.zarr").datasets) == ["beat", "biwi"]
    refused = CliRunner().invoke(app, ["demo", "--out", str(tmp_path / "none"), "--joint", "--no-train"])
    assert refused.exit_code != 0 and "--no-train" in refused.output and not (tmp_path / "none").exists()
