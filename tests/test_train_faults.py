"""Training refuses bad data and bad states with a clear error; a torn metrics line does not block --resume."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import zarr

from fdtools.errors import TrainingError
from fdtools.pipeline import load_pipeline
from fdtools.train import checkpoint as ckpt_io
from fdtools.train.loop import train
from tests.test_train import TINY, _build_store


@pytest.fixture(scope="module")
def rig_store(tmp_path_factory) -> Path:
    return _build_store(tmp_path_factory.mktemp("beat_faults"), "beat", subjects=2, sentences=3, seconds=2.0, vertices=None)


def _pipeline(epochs: int = 1, *extra: str):
    return load_pipeline("beat-demo", TINY + ["split.scheme=tiny", f"train.epochs={epochs}", "train.max_steps_per_epoch=2", *extra])


def test_nan_frames_stop_training(tmp_path):
    store = _build_store(tmp_path, "beat", subjects=2, sentences=3, seconds=2.0, vertices=None)
    frames = zarr.open_array(str(store / "beat" / "frames"), mode="r+")
    frames[5, 0] = np.nan  # inside the training split (sequence 0 is held out for validation, but 5 < its length too)
    frames[frames.shape[0] - 200, 1] = np.inf
    with pytest.raises(TrainingError, match="NaN/Inf"):
        train(_pipeline(), store, tmp_path / "run")


def test_non_finite_loss_stops_training(rig_store, tmp_path, monkeypatch):
    import fdtools.train.loop as loop

    monkeypatch.setattr(loop, "masked_loss", lambda pred, *a, **k: pred.sum() * float("nan"))
    with pytest.raises(TrainingError, match="non-finite training loss"):
        train(_pipeline(), rig_store, tmp_path / "run")


def test_torn_last_metrics_line_does_not_block_resume(rig_store, tmp_path):
    run = tmp_path / "run"
    train(_pipeline(1), rig_store, run)
    with open(run / ckpt_io.METRICS, "a") as fh:
        fh.write('{"epoch": 1, "step": 4, "train_lo')  # killed mid-write
    summary = train(_pipeline(2), rig_store, run, resume=True)
    assert summary["last"]["epoch"] == 1
    assert [r["epoch"] for r in ckpt_io.read_metrics(run)] == [0, 1]


def test_corrupt_metrics_in_the_middle_names_the_file(tmp_path):
    (tmp_path / ckpt_io.METRICS).write_text('{"epoch": 0}\nnot json\n{"epoch": 1}\n')
    with pytest.raises(ValueError, match=r"metrics.jsonl: line 2"):
        ckpt_io.read_metrics(tmp_path)


def test_checkpoint_not_matching_the_model_names_the_shapes(rig_store, tmp_path):
    run = tmp_path / "run"
    train(_pipeline(1), rig_store, run)
    ckpt = torch.load(run / ckpt_io.LAST, weights_only=True)
    key = next(k for k, v in ckpt["model"].items() if v.ndim == 2)
    ckpt["model"][key] = torch.zeros(ckpt["model"][key].shape[0] + 1, ckpt["model"][key].shape[1])
    torch.save(ckpt, run / ckpt_io.LAST)
    with pytest.raises(TrainingError) as info:
        train(_pipeline(2), rig_store, run, resume=True)
    assert key in str(info.value) and "shape" in str(info.value) and ckpt_io.LAST in str(info.value)


def test_filled_frames_are_left_out_of_the_loss(tmp_path):
    from typer.testing import CliRunner

    from fdtools.cli import app
    from fdtools.ingest import ingest
    from fdtools.store import open_store
    from fdtools.train.data import DataSpec, WindowDataset, collate

    src = tmp_path / "llf"
    assert CliRunner().invoke(app, ["synth", "livelink", str(src), "--subjects", "1", "--sentences", "1", "--seconds", "2"]).exit_code == 0
    csv_path = next(src.rglob("*.csv"))
    lines = csv_path.read_text().splitlines()
    for k in (5, 6, 7):
        lines[k] = lines[k].split(",")[0] + ",0"  # tracking lost
    csv_path.write_text("\n".join(lines) + "\n")
    ingest("livelink", src, tmp_path / "s.zarr")
    ds = open_store(tmp_path / "s.zarr")["livelink"]
    name = ds.sequences[0]
    spec = DataSpec(store_path=str(tmp_path / "s.zarr"), dataset="livelink", members=[name], subject_index={ds.subjects[0]: 0},
                    fallback_subject=0, stride=1, window_frames=None, seed=0)
    batch = collate([WindowDataset(spec)[0]])
    assert batch["mask"][0, 4:8].tolist() == [True] * 4
    assert batch["loss_mask"][0, 4:8].tolist() == [False, False, False, True]  # data rows 5-7 are frames 4-6
    assert int(batch["loss_mask"].sum()) == int(batch["mask"].sum()) - 3
