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
    # the runs sampled their test audio (and the shared real speech, when present) into one animation store
    from fdtools.store.validate import validate_store

    predictions = out / "predictions.zarr"
    assert validate_store(predictions) == []
    animation = fdtools.open_store(predictions)
    assert sorted(animation.datasets) == ["beat", "biwi"]
    for name in animation.datasets:
        ds = animation[name]
        assert summary["predictions"][name]["n_sequences"] == len(ds.sequences) > 0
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

