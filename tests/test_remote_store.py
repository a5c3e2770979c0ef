"""Stores read from fsspec URLs: a store served over HTTP by a local server on 127.0.0.1."""

from __future__ import annotations

import functools
import json
import threading
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

import numpy as np
import pytest
from typer.testing import CliRunner

from fdtools.cli import app
from fdtools.errors import StoreError
from fdtools.store import open_store
from fdtools.store.validate import validate_store

from tests.test_train import TINY, _build_store

pytest.importorskip("aiohttp")  # fsspec's HTTP filesystem
runner = CliRunner()


class _QuietHandler(SimpleHTTPRequestHandler):
    requests: list[str] = []

    def log_message(self, *args) -> None:  # keep the test output clean
        pass

    def do_GET(self) -> None:
        _QuietHandler.requests.append(self.path)
        super().do_GET()


@pytest.fixture(scope="module")
def served_store(tmp_path_factory):
    """(local path, URL) of a small BEAT store served read-only; the server stops after the module
    (and in any case after 300 s, so a hung test cannot leave it running)."""
    root = tmp_path_factory.mktemp("served")
    store = _build_store(root, "beat", subjects=2, sentences=3, seconds=2.0, vertices=None)
    from fdtools.audio.encoders import get_encoder
    from fdtools.audio.features import ensure_features
    from fdtools.pipeline import load_pipeline

    audio = load_pipeline("beat-demo", TINY).audio
    ensure_features(str(store), "beat", get_encoder(audio.encoder, **audio.options))  # a published store carries its cache
    server = ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(_QuietHandler, directory=str(root)))
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.1}, daemon=True)
    thread.start()
    deadline = threading.Timer(300, server.shutdown)
    deadline.daemon = True
    deadline.start()
    try:
        yield store, f"http://127.0.0.1:{server.server_address[1]}/{store.name}"
    finally:
        deadline.cancel()
        server.shutdown()
        server.server_close()
        thread.join(10)


def test_open_store_reads_the_same_data_over_http(served_store):
    local_path, url = served_store
    local, remote = open_store(local_path), open_store(url)
    assert remote.is_remote and remote.datasets == local.datasets == ["beat"]
    assert remote.fingerprint == local.fingerprint
    a, b = local["beat"], remote["beat"]
    assert a.sequences == b.sequences and a.channel_names == b.channel_names and a.splits == b.splits
    name = a.sequences[1]
    np.testing.assert_array_equal(a.sequence(name).frames, b.sequence(name).frames)
    np.testing.assert_array_equal(a.sequence(name).read_frames(5, 40), b.sequence(name).read_frames(5, 40))
    np.testing.assert_array_equal(a.sequence(name).audio, b.sequence(name).audio)
    np.testing.assert_array_equal(a.stats["mean"], b.stats["mean"])
    with pytest.raises(StoreError, match="read-only"):
        open_store(url, mode="r+")


def test_info_and_validate_commands_and_missing_url(served_store):
    _, url = served_store
    result = runner.invoke(app, ["validate", url])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["info", url, "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["path"] == url and summary["size_bytes"] is None and summary["datasets"][0]["sequences"] == 6
    with pytest.raises(StoreError):
        open_store(url.rsplit("/", 1)[0] + "/nothing-here.zarr")


def test_training_reads_windows_from_the_url_in_dataloader_workers(served_store, tmp_path):
    _, url = served_store
    result = runner.invoke(app, ["train", url, "--pipeline", "beat-demo", "--out", str(tmp_path / "run"), *TINY, "split.scheme=tiny",
                                 "train.epochs=1", "train.max_steps_per_epoch=2", "train.num_workers=1", "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout[result.stdout.index("{"):])
    assert summary["global_step"] == 2
    from fdtools.train.checkpoint import find_checkpoint, load_checkpoint

    assert load_checkpoint(find_checkpoint(tmp_path / "run"))["data"]["store_path"] == url


def test_consolidated_store_opens_in_fewer_requests_and_stays_current(served_store):
    local_path, url = served_store

    def requests_to_read_metadata() -> int:
        _QuietHandler.requests.clear()
        ds = open_store(url)["beat"]
        _ = ds.splits, ds.channel_names, ds.sequences
        return len(_QuietHandler.requests)

    plain = requests_to_read_metadata()
    result = runner.invoke(app, ["consolidate", str(local_path), "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["nodes"] > 10
    consolidated = requests_to_read_metadata()
    assert consolidated < plain

    ds = open_store(local_path, mode="r+")["beat"]  # the writer adds a split after publishing
    names = ds.sequences
    ds.write_split("later", {"train": names[:4], "test": names[4:]}, seed=None)
    assert "later" in open_store(url)["beat"].splits  # the consolidated copy was refreshed
    assert validate_store(local_path) == []
