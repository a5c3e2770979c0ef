"""Training end to end on tiny synthetic stores: windows and masks, checkpoints, resume,
reproducibility, sampling from a run directory, vertex and rig paths, and the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from fdtools.pipeline import load_pipeline
from fdtools.train.checkpoint import load_checkpoint, read_metrics

TINY = ["model.feature_dim=16", "model.gru_dim=16", "model.gru_layers=2", "audio.options.dim=8",
        "diffusion.num_train_timesteps=20", "train.batch_size=2", "train.window_frames=20", "train.val_max_frames=30",
        "train.lr=0.003"]


def _build_store(root: Path, fmt: str, **sizes) -> Path:
    from fdtools.ingest import ingest
    from fdtools.store import open_store
    from fdtools.synth import get_synth

    write, _ = get_synth(fmt)
    write(root / "src", seed=0, **sizes)
    options = {"vertices": sizes["vertices"]} if sizes.get("vertices") else {}
    regions = root / "src" / "regions"
    ingest(fmt, root / "src", root / "store.zarr", options=options, regions=regions if regions.is_dir() else None)
    ds = open_store(root / "store.zarr", mode="r+")[fmt]
    names = ds.sequences
    # first and last sequence held out, so both end subjects stay in training
    ds.write_split("tiny", {"train": names[1:-1], "val": names[:1], "test": names[-1:]}, params={"note": "test"}, seed=None)
    return root / "store.zarr"


@pytest.fixture(scope="module")
def rig_store(tmp_path_factory) -> Path:
    return _build_store(tmp_path_factory.mktemp("beat"), "beat", subjects=2, sentences=3, seconds=2.0, vertices=None)


@pytest.fixture(scope="module")
def vertex_store(tmp_path_factory) -> Path:
    return _build_store(tmp_path_factory.mktemp("biwi"), "biwi", subjects=2, sentences=2, seconds=1.5, vertices=120)


def rig_pipeline(*extra: str):
    return load_pipeline("beat-demo", TINY + ["split.scheme=tiny", "train.epochs=2", *extra])


def test_windows_are_seeded_padded_and_masked(rig_store):
    from fdtools.store import open_store
    from fdtools.train.data import DataSpec, WindowDataset, collate

    ds = open_store(rig_store)["beat"]
    names = ds.sequences[:3]
    spec = DataSpec(store_path=str(rig_store), dataset="beat", members=names + [names[0] + "@0:0.3"], subject_index={"1": 0, "2": 1},
                    fallback_subject=0, stride=2, window_frames=25, seed=3)
    data = WindowDataset(spec)
    items = [data[i] for i in range(4)]
    assert [it["length"] for it in items[:3]] == [25, 25, 25]
    assert items[3]["length"] == 9  # a 0.3 s window of a 30 fps (stride-2) sequence
    assert "audio_features" not in items[0] and items[0]["audio"].shape[0] == round(25 * 2 * 16000 / 60) + 80
    batch = collate(items)
    assert batch["frames"].shape == (4, 25, ds.n_channels)
    assert batch["mask"].sum(1).tolist() == [25, 25, 25, 9]
    assert batch["frames"][3, 9:].abs().sum() == 0
    assert batch["audio"].shape[0] == 4
    # the same (seed, epoch, index) gives the same window; another epoch another one
    again = WindowDataset(spec)[0]["frames"]
    torch.testing.assert_close(again, items[0]["frames"])
    data.set_epoch(1)
    assert not torch.equal(data[0]["frames"], items[0]["frames"])
    # frames are the stored frames at the stride
    seq = ds.sequence(names[0])
    full = torch.from_numpy(np.asarray(seq.frames[::2]))
    assert any(torch.equal(full[s:s + 25], items[0]["frames"]) for s in range(len(full) - 24))


def test_a_window_that_stops_before_the_end_keeps_its_own_cached_audio(rig_store):
    """At 30 fps the cached 50 Hz features are stretched onto the member's frames: only the member's own."""
    from types import SimpleNamespace

    from fdtools.store import open_store
    from fdtools.train.data import DataSpec, WindowDataset

    ds = open_store(rig_store)["beat"]
    name = ds.sequences[0]
    n_50hz = int(ds.sequence(name).n_samples / 320)
    clock = np.repeat(np.arange(n_50hz, dtype=np.float32)[:, None], 4, axis=1)  # feature value = its 50 Hz frame index
    spec = DataSpec(store_path=str(rig_store), dataset="beat", members=[f"{name}@0:1", f"{name}@1:", name], subject_index={"1": 0, "2": 1},
                    fallback_subject=0, stride=2, window_frames=None, feature_key="clock")
    data = WindowDataset(spec)
    data._ds, data._features = ds, SimpleNamespace(get=lambda _: clock)
    first, second, whole = (data[i]["audio_features"][:, 0].numpy() for i in range(3))
    assert len(first) == 60 and abs(first[-1] - 50) <= 1  # 1 s = 50 encoder frames, not the whole take squeezed in
    assert abs(second[0] - 50) <= 1 and abs(second[-1] - (n_50hz - 1)) <= 1
    assert abs(whole[-1] - (n_50hz - 1)) <= 1  # a whole take keeps all of its audio (the reference)


def test_training_writes_a_self_contained_run(rig_store, tmp_path):
    from fdtools.train.loop import train

    summary = train(rig_pipeline("train.num_workers=1"), rig_store, tmp_path / "run")  # the worker opens the store itself
    run = tmp_path / "run"
    assert {p.name for p in run.iterdir()} >= {"best.pt", "last.pt", "metrics.jsonl", "pipeline.json"}
    records = read_metrics(run)
    assert [r["epoch"] for r in records] == [0, 1] and all(np.isfinite(r["val_loss"]) for r in records)
    ckpt = load_checkpoint(run / "last.pt")  # weights_only=True
    from fdtools.store import open_store

    store = open_store(rig_store)
    assert ckpt["data"]["store_fingerprint"] == store.fingerprint
    assert ckpt["data"]["channel_names"] == store["beat"].channel_names
    assert ckpt["pipeline"]["train"]["epochs"] == 2 and ckpt["model_config"]["n_channels"] == store["beat"].n_channels
    assert ckpt["model"]["target_std"].shape == (store["beat"].n_channels,)
    assert summary["feature_key"] in store["beat"].feature_keys  # the frozen front end was cached
    with pytest.raises(Exception, match="not an fdtools checkpoint|not a loadable"):
        bad = tmp_path / "bad.pt"
        bad.write_bytes(b"not a checkpoint")
        load_checkpoint(bad)


def test_resume_continues_exactly_where_it_stopped(rig_store, tmp_path):
    from fdtools.train.loop import train

    train(rig_pipeline("train.epochs=3"), rig_store, tmp_path / "full")
    train(rig_pipeline("train.epochs=2"), rig_store, tmp_path / "part")
    train(rig_pipeline("train.epochs=3"), rig_store, tmp_path / "part", resume=True)
    full, part = load_checkpoint(tmp_path / "full" / "last.pt"), load_checkpoint(tmp_path / "part" / "last.pt")
    assert full["epoch"] == part["epoch"] == 2
    for key, value in full["model"].items():
        torch.testing.assert_close(part["model"][key], value, rtol=0, atol=0, msg=key)
    assert [r["train_loss"] for r in read_metrics(tmp_path / "full")] == [r["train_loss"] for r in read_metrics(tmp_path / "part")]


def test_cosine_schedule_decays_per_step_and_an_interrupted_run_resumes_on_the_same_curve(rig_store, tmp_path):
    from fdtools.pipeline.train_config import TrainConfig
    from fdtools.train.loop import scheduled_lr, train

    cfg = TrainConfig(lr=1e-3, lr_schedule="cosine")
    assert scheduled_lr(cfg, 0, 10) == pytest.approx(1e-3)
    assert scheduled_lr(cfg, 5, 10) == pytest.approx(5e-4)
    assert 0 < scheduled_lr(cfg, 9, 10) < scheduled_lr(cfg, 8, 10) < 1e-4
    assert scheduled_lr(TrainConfig(lr=1e-3), 9, 10) == 1e-3

    class Interrupted(Exception):
        pass

    def stop_after_second_epoch(event, info):
        if event == "epoch_end" and info["epoch"] == 1:
            raise Interrupted

    cosine = rig_pipeline("train.epochs=3", "train.lr_schedule=cosine")
    train(cosine, rig_store, tmp_path / "full")
    with pytest.raises(Interrupted):
        train(cosine, rig_store, tmp_path / "part", reporter=stop_after_second_epoch)
    train(cosine, rig_store, tmp_path / "part", resume=True)
    full, part = load_checkpoint(tmp_path / "full" / "last.pt"), load_checkpoint(tmp_path / "part" / "last.pt")
    for key, value in full["model"].items():
        torch.testing.assert_close(part["model"][key], value, rtol=0, atol=0, msg=key)
    lrs = [r["lr"] for r in read_metrics(tmp_path / "full")]
    assert lrs == [r["lr"] for r in read_metrics(tmp_path / "part")]
    assert lrs[0] > lrs[1] > lrs[2] > 0 and lrs[0] < 0.003  # the lr of each epoch's last step


def test_loss_goes_down(rig_store, tmp_path):
    from fdtools.train.loop import train

    train(rig_pipeline("train.epochs=20", "train.lr=0.01"), rig_store, tmp_path / "run")
    records = read_metrics(tmp_path / "run")
    assert records[-1]["train_loss"] < 0.7 * records[0]["train_loss"]
    assert min(r["val_loss"] for r in records) < 0.8 * records[0]["val_loss"]
    assert load_checkpoint(tmp_path / "run" / "best.pt")["best"]["value"] == min(r["val_loss"] for r in records)


def test_sampling_from_the_run_directory(rig_store, tmp_path):
    from fdtools.sample import generate, load_run
    from fdtools.store import open_store
    from fdtools.train.loop import train

    train(rig_pipeline(), rig_store, tmp_path / "run")
    run = load_run(tmp_path / "run")
    seq = open_store(rig_store)["beat"].sequence(open_store(rig_store)["beat"].sequences[-1])
    a = generate(run, seq.audio, scheduler="ddim", steps=5, seed=1)
    b = generate(run, seq.audio, scheduler="ddim", steps=5, seed=1)
    c = generate(run, seq.audio, scheduler="ddpm", steps=None, seed=2)
    assert a.shape == (int(seq.n_samples / 16000 * 30), seq.dataset.n_channels) and np.isfinite(a).all()
    np.testing.assert_array_equal(a, b)
    assert c.shape == a.shape and not np.array_equal(a, c)
    calls = []
    original = run.model.audio_encoder.frontend
    run.model.audio_encoder.frontend = lambda x: calls.append(1) or original(x)
    generate(run, seq.audio, scheduler="ddpm", steps=6)
    assert len(calls) == 1  # audio is encoded once per utterance, not per denoising step


def test_vertex_training_and_sampling(vertex_store, tmp_path):
    from fdtools.sample import generate, load_run
    from fdtools.store import open_store
    from fdtools.train.loop import train

    pipe = load_pipeline("biwi-demo", TINY + ["split.scheme=tiny", "train.epochs=2"])
    train(pipe, vertex_store, tmp_path / "run")
    run = load_run(tmp_path / "run", "last")
    assert run.model.style is not None and run.model.config.resolved_noise_encoder == "conv_pool"
    ds = open_store(vertex_store)["biwi"]
    seq = ds.sequence(ds.splits["tiny"]["test"][0])
    out = generate(run, seq.audio, n_frames=10, subject=seq.subject, template=seq.template, scheduler="ddim", steps=3)
    assert out.shape == (10, ds.n_channels) and np.isfinite(out).all()
    # stays near the face: predictions are template + a (standardised) displacement
    assert np.abs(out - seq.template.reshape(1, -1)).mean() < 10 * float(ds.stats_displacement["std"].mean()) + 1e-6
    with pytest.raises(Exception, match="not a training subject"):
        generate(run, seq.audio, subject="nobody")


def test_fine_tuned_hubert_trains_on_raw_audio(rig_store, tmp_path):
    transformers = pytest.importorskip("transformers")
    from fdtools.sample import generate, load_run
    from fdtools.train.loop import train

    hub = tmp_path / "hubert"
    cfg = transformers.HubertConfig(hidden_size=16, num_hidden_layers=3, num_attention_heads=2, intermediate_size=32,
                                    conv_dim=(8,) * 7, num_conv_pos_embeddings=8, num_conv_pos_embedding_groups=2)
    transformers.HubertModel(cfg).save_pretrained(hub)
    pipe = rig_pipeline("train.epochs=1", f"audio.encoder=hubert:{hub}", "audio.options={freeze: none}")
    summary = train(pipe, rig_store, tmp_path / "run")
    assert summary["feature_key"] is None  # fine-tuned end to end: nothing cached
    ckpt = load_checkpoint(tmp_path / "run" / "last.pt")
    assert any(k.startswith("audio_encoder.backbone.encoder.layers.2.") for k in ckpt["model"])
    run = load_run(tmp_path / "run")
    assert generate(run, np.random.default_rng(0).uniform(-0.5, 0.5, 8000).astype(np.float32), steps=2).shape[0] == 15


def test_cli_train_and_resume(rig_store, tmp_path):
    from typer.testing import CliRunner

    from fdtools.cli import app

    runner = CliRunner()
    args = ["train", str(rig_store), "--pipeline", "beat-demo", "--out", str(tmp_path / "run"), *TINY, "split.scheme=tiny", "train.epochs=1"]
    result = runner.invoke(app, args + ["--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout[result.stdout.index("{"):])
    assert summary["epochs"] == 1 and summary["global_step"] > 0
    again = runner.invoke(app, args)
    assert again.exit_code != 0 and "--resume" in again.output
    resumed = runner.invoke(app, args[:-1] + ["train.epochs=2", "--resume"])
    assert resumed.exit_code == 0, resumed.output
    assert [r["epoch"] for r in read_metrics(tmp_path / "run")] == [0, 1]
    bad = runner.invoke(app, ["train", str(rig_store), "--pipeline", "beat-demo", "--out", str(tmp_path / "r2"), "split.scheme=nope"])
    assert bad.exit_code != 0


def test_long_takes_give_proportionally_more_windows(tmp_path):
    from fdtools.store import open_store
    from fdtools.train.data import windows_per_member

    store = _build_store(tmp_path, "beat", subjects=1, sentences=2, seconds=4.0, vertices=None)
    ds = open_store(store)["beat"]
    members = ds.sequences
    n_frames = [ds.sequence(m).n_frames for m in members]  # 60 fps
    items = windows_per_member(ds, members, window_frames=30, stride=2, mode="proportional")
    for member, frames in zip(members, n_frames):
        assert items.count(member) == max(1, round(frames / 60))
    assert windows_per_member(ds, members, 30, 2, "one") == members
    assert windows_per_member(ds, members, None, 2, "proportional") == members
    half = f"{members[0]}@0:1"  # a one-second window member holds one 1 s training window
    assert windows_per_member(ds, [half], 30, 2, "proportional") == [half]
