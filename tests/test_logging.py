"""--verbose/--quiet set the standard logging level; train.tensorboard writes TensorBoard events."""

from __future__ import annotations

import logging
import sys

import pytest
from typer.testing import CliRunner

from fdtools.cli import app
from fdtools.cli._common import progress
from fdtools.cli._logging import configure
from fdtools.errors import ConfigError

from tests.test_train import TINY, _build_store

runner = CliRunner()


@pytest.fixture
def restore_logging():
    yield
    configure()


def test_verbosity_levels_and_quiet_hides_progress(restore_logging):
    assert configure(verbose=0) == logging.WARNING and not progress().disable
    assert configure(verbose=1) == logging.INFO
    assert configure(verbose=5) == logging.DEBUG
    assert configure(quiet=True) == logging.ERROR and progress().disable
    assert logging.getLogger("fdtools.train.loop").getEffectiveLevel() == logging.ERROR
    assert len([h for h in logging.getLogger("fdtools").handlers if getattr(h, "_fdtools_cli", False)]) == 1


def test_verbose_train_logs_epochs_and_writes_tensorboard_events(tmp_path, caplog, restore_logging):
    pytest.importorskip("tensorboard")
    store = _build_store(tmp_path, "beat", subjects=2, sentences=3, seconds=2.0, vertices=None)
    run = tmp_path / "run"
    with caplog.at_level(logging.INFO, logger="fdtools"):
        result = runner.invoke(app, ["-v", "train", str(store), "--pipeline", "beat-demo", "--out", str(run), *TINY,
                                     "split.scheme=tiny", "train.epochs=2", "train.max_steps_per_epoch=1", "train.tensorboard=true"])
    assert result.exit_code == 0, result.output
    assert [r.getMessage().split(":")[0] for r in caplog.records if r.name == "fdtools.train.loop"] == ["epoch 1/2", "epoch 2/2"]
    events = list((run / "tensorboard").glob("events.out.tfevents.*"))
    assert events and events[0].stat().st_size > 0

    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    curves = EventAccumulator(str(run / "tensorboard"))
    curves.Reload()
    assert len(curves.Scalars("loss/train")) == 2 and len(curves.Scalars("loss/val")) == 2


def test_tensorboard_missing_names_the_extra(monkeypatch, tmp_path):
    from fdtools.train.loop import tensorboard_writer

    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)
    with pytest.raises(ConfigError, match=r"fdtools\[tensorboard\]"):
        tensorboard_writer(tmp_path)


def test_lines_written_to_a_pipe_are_not_wrapped(tmp_path):
    """`make demo > log`: a long line stays one line (rich would wrap it at 80 columns mid-word)."""
    import os
    import subprocess
    from pathlib import Path

    from fdtools.synth.facegood import write as synth_facegood

    synth_facegood(tmp_path / "src", sentences=1, seconds=1.0)
    deep = tmp_path / ("a-rather-long-folder-name-" * 3) / "store.zarr"
    repo = Path(__file__).resolve().parents[1]
    done = subprocess.run([sys.executable, "-c", "from fdtools.cli import main; main()", "ingest", "facegood", str(tmp_path / "src"),
                           "--out", str(deep)], capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(repo)}, timeout=120)
    assert done.returncode == 0, done.stderr
    written = [line for line in done.stdout.splitlines() if "frames written to" in line]
    assert len(written) == 1 and written[0].rstrip().endswith(" s") and str(deep) in written[0] and len(written[0]) > 80
