"""DDP on the CPU: two gloo processes train one tiny model and end with identical weights."""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path

import pytest
import torch
import torch.multiprocessing as mp

from tests.test_train import TINY, _build_store  # noqa: F401  (shared tiny-store builder)

try:
    from tests.test_remote_store import served_store  # noqa: F401  (a small store served over HTTP on 127.0.0.1)
except pytest.skip.Exception:  # no fsspec HTTP support (aiohttp): only the URL test skips
    @pytest.fixture
    def served_store():
        pytest.skip("reading a store over HTTP needs aiohttp (fdtools[remote])")


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _worker(rank: int, world: int, port: int, store: str, out: str, result_dir: str) -> None:
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), RANK=str(rank), WORLD_SIZE=str(world), LOCAL_RANK=str(rank))
    torch.set_num_threads(1)
    from fdtools.pipeline import load_pipeline
    from fdtools.train.distributed import init_distributed, shutdown
    from fdtools.train.loop import Trainer

    info = init_distributed("cpu")
    try:
        pipe = load_pipeline("beat-demo", TINY + ["split.scheme=tiny", "train.epochs=2", "model.dropout=0.3", "train.windows_per_take=one"])
        trainer = Trainer(pipe, store, out, dist_info=info)
        initial = {k: v.clone() for k, v in trainer.model.state_dict().items()}
        summary = trainer.fit()
        torch.save({"final": trainer.model.state_dict(), "initial": initial, "steps": summary["global_step"]}, Path(result_dir) / f"rank{rank}.pt")
    finally:
        shutdown(info)


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    return _build_store(tmp_path_factory.mktemp("ddp"), "beat", subjects=2, sentences=3, seconds=2.0, vertices=None)


def test_two_gloo_ranks_hold_identical_weights(store, tmp_path):
    if not torch.distributed.is_available() or not torch.distributed.is_gloo_available():
        pytest.skip("torch.distributed with gloo is not available")
    # the feature cache is written before the ranks start, as `fdtools features` would
    from fdtools.audio.encoders import get_encoder
    from fdtools.audio.features import ensure_features

    ensure_features(str(store), "beat", get_encoder("logmel"))
    mp.spawn(_worker, args=(2, _free_port(), str(store), str(tmp_path / "run"), str(tmp_path)), nprocs=2, join=True)
    r0 = torch.load(tmp_path / "rank0.pt", weights_only=True)
    r1 = torch.load(tmp_path / "rank1.pt", weights_only=True)
    assert r0["steps"] == r1["steps"] == 2 * 1  # 4 training sequences / 2 ranks / batch 2, for 2 epochs
    changed = False
    for key, value in r0["final"].items():
        torch.testing.assert_close(r1["final"][key], value, rtol=0, atol=0, msg=key)
        changed |= not torch.equal(value, r0["initial"][key])
    assert changed, "training did not update the weights"
    assert (tmp_path / "run" / "best.pt").is_file() and (tmp_path / "run" / "metrics.jsonl").read_text().count("\n") == 2


def _url_worker(rank: int, world: int, port: int, url: str, out: str, result_dir: str) -> None:
    """Train one epoch from the store URL, then resume in a second Trainer from rank 0's checkpoint to epoch 2."""
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), RANK=str(rank), WORLD_SIZE=str(world), LOCAL_RANK=str(rank))
    torch.set_num_threads(1)
    from fdtools.pipeline import load_pipeline
    from fdtools.train.distributed import init_distributed, shutdown
    from fdtools.train.loop import Trainer

    info = init_distributed("cpu")
    try:
        results = {}
        for label, epochs, resume in (("first", 1, False), ("resumed", 2, True)):
            pipe = load_pipeline("beat-demo", TINY + ["split.scheme=tiny", f"train.epochs={epochs}", "train.windows_per_take=one"])
            trainer = Trainer(pipe, url, out, resume=resume, dist_info=info)
            started = {k: v.clone() for k, v in trainer.model.state_dict().items()}
            summary = trainer.fit()
            results[label] = {"final": trainer.model.state_dict(), "started": started, "steps": summary["global_step"]}
        torch.save(results, Path(result_dir) / f"rank{rank}.pt")
    finally:
        shutdown(info)


@pytest.mark.slow
def test_two_gloo_ranks_train_from_a_store_url_and_resume_from_the_rank0_checkpoint(served_store, tmp_path):
    """Two ranks read one store over HTTP (fsspec), rank 0 checkpoints, a second Trainer on both ranks resumes from it."""
    if not torch.distributed.is_available() or not torch.distributed.is_gloo_available():
        pytest.skip("torch.distributed with gloo is not available")
    _, url = served_store
    run = tmp_path / "run"
    mp.spawn(_url_worker, args=(2, _free_port(), url, str(run), str(tmp_path)), nprocs=2, join=True)
    from fdtools.train.checkpoint import load_checkpoint

    r0, r1 = (torch.load(tmp_path / f"rank{r}.pt", weights_only=True) for r in (0, 1))
    after_first = r0["first"]
    assert after_first["steps"] == 1 and r0["resumed"]["steps"] == r1["resumed"]["steps"] == 2  # 4 training sequences / 2 ranks / batch 2 per epoch
    r0, r1 = r0["resumed"], r1["resumed"]
    continued = False
    for key, value in r0["final"].items():
        torch.testing.assert_close(r1["final"][key], value, rtol=0, atol=0, msg=key)
        # both ranks started the resumed launch from the weights rank 0 saved after the first epoch
        torch.testing.assert_close(r1["started"][key], after_first["final"][key], rtol=0, atol=0, msg=key)
        continued |= not torch.equal(value, after_first["final"][key])
    assert continued, "the resumed epoch did not update the weights"
    epochs = [json.loads(line)["epoch"] for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert epochs == [0, 1] and load_checkpoint(run / "last.pt")["data"]["store_path"] == url
