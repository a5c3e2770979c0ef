"""The embedded default job runs end to end."""

from __future__ import annotations

import fdtools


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
    # a second run reuses the data steps instead of redoing them
    from fdtools.demo import run_demo

    messages: list[str] = []
    run_demo(out, train=False, log=messages.append)
    assert messages and not any(m.startswith(("synth", "ingest", "split")) for m in messages)

