"""Joint training (one trunk, per-dataset heads) on a tiny store holding a vertex and a rig dataset:
pipeline resolution, balanced mixed batches, collation and masking, checkpoint round trips, head
selection for sampling (API and CLI)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from fdtools.errors import ConfigError
from fdtools.pipeline import load_pipeline
from fdtools.train.checkpoint import load_checkpoint, read_metrics

TINY = ["model.feature_dim=16", "model.gru_dim=16", "model.gru_layers=2", "audio.options.dim=8",
        "diffusion.num_train_timesteps=20", "train.batch_size=4", "train.lr=0.003", "split.scheme=tiny",
        "heads.biwi.train.window_frames=20", "heads.beat.train.window_frames=24", "heads.biwi.train.val_max_frames=30",
        "heads.beat.train.val_max_frames=30"]


def joint_pipeline(*extra: str):
    return load_pipeline("joint-demo", TINY + ["train.epochs=2", *extra])


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    from fdtools.ingest import ingest
    from fdtools.store import open_store
    from fdtools.synth import get_synth

    root = tmp_path_factory.mktemp("joint")
    path = root / "store.zarr"
    for fmt, sizes in (("biwi", dict(subjects=2, sentences=2, seconds=1.5, vertices=120)), ("beat", dict(subjects=2, sentences=3, seconds=2.0))):
        write, _ = get_synth(fmt)
        write(root / fmt, seed=0, **sizes)
        regions = root / fmt / "regions"
        ingest(fmt, root / fmt, path, options={"vertices": sizes["vertices"]} if "vertices" in sizes else {},
               regions=regions if regions.is_dir() else None)
        ds = open_store(path, mode="r+")[fmt]
        names = ds.sequences
        ds.write_split("tiny", {"train": names[1:-1], "val": names[:1], "test": names[-1:]}, params={"note": "test"}, seed=None)
    return path


@pytest.fixture(scope="module")
def joint_run(store, tmp_path_factory) -> Path:
    from fdtools.train.loop import train

    out = tmp_path_factory.mktemp("run") / "joint"
    train(joint_pipeline(), store, out)
    return out


def test_heads_resolve_to_single_dataset_pipelines():
    pipe = joint_pipeline()
    assert pipe.is_joint and list(pipe.heads) == ["biwi", "beat"]
    beat = pipe.head_pipeline("beat")
    assert (beat.dataset, beat.model.noise_encoder, beat.model.target, beat.train.motion_fps) == ("beat", "linear", "absolute", 30)
    assert beat.model.gru_dim == 16 and beat.train.batch_size == 4 and beat.split.scheme == "tiny"  # shared from the top level
    assert not beat.is_joint and "heads" not in beat.to_dict()
    with pytest.raises(ConfigError, match="shared by every head"):
        load_pipeline("joint-demo", ["heads.beat.model.gru_dim=8"]).head_pipeline("beat")
    with pytest.raises(ConfigError, match="no head 'vocaset'"):
        pipe.head_pipeline("vocaset")


def test_balanced_batches_follow_the_weights_and_are_seeded():
    from fdtools.train.joint import BalancedBatches

    sampler = BalancedBatches([5, 50], [3.0, 1.0], batch_size=8, seed=1, steps=200)
    batches = list(sampler)
    heads = np.array([h for b in batches for h, _ in b])
    assert len(batches) == 200 and all(len(b) == 8 for b in batches)
    assert abs((heads == 0).mean() - 0.75) < 0.03  # weight 3:1 although head 0 has 10x fewer windows
    assert any(len({h for h, _ in b}) == 2 for b in batches)  # batches mix datasets
    small = [i for b in batches for h, i in b if h == 0]
    assert np.bincount(small, minlength=5).min() >= len(small) // 5 - 1  # walked in permutations: even coverage
    assert list(BalancedBatches([5, 50], [3.0, 1.0], 8, seed=1, steps=200)) == batches
    sampler.set_epoch(1)
    assert list(sampler) != batches


def test_mixed_batch_collation_and_masking(store):
    from fdtools.train.data import DataSpec, WindowDataset
    from fdtools.train.joint import JointWindows, collate_mixed

    from fdtools.store import open_store

    st = open_store(store)
    common = dict(store_path=str(store), subject_index={}, fallback_subject=0)
    biwi = WindowDataset(DataSpec(dataset="biwi", members=st["biwi"].sequences[:2], window_frames=10, **common))
    beat_members = [st["beat"].sequences[0], st["beat"].sequences[0] + "@0:0.2"]
    beat = WindowDataset(DataSpec(dataset="beat", members=beat_members, stride=2, window_frames=16, **common))
    data = JointWindows(["biwi", "beat"], [biwi, beat])
    items = [data[(1, 0)], data[(0, 0)], data[(1, 1)], data[(0, 1)]]
    batch = collate_mixed(items)
    assert batch["heads"] == ["beat", "biwi", "beat", "biwi"]
    assert batch["mask"].shape == (4, 16) and batch["mask"].sum(1).tolist() == [16, 10, 6, 10]
    g_biwi, g_beat = batch["groups"]["biwi"], batch["groups"]["beat"]
    assert g_biwi["index"].tolist() == [1, 3] and g_beat["index"].tolist() == [0, 2]
    assert g_biwi["frames"].shape == (2, 16, st["biwi"].n_channels) and g_beat["frames"].shape == (2, 16, st["beat"].n_channels)
    assert g_biwi["frames"][:, 10:].abs().sum() == 0 and g_beat["frames"][1, 6:].abs().sum() == 0  # padding is zeros
    assert torch.equal(g_beat["mask"], batch["mask"][[0, 2]]) and torch.equal(g_biwi["mask"], batch["mask"][[1, 3]])
    assert g_biwi["template"].shape == (2, st["biwi"].n_channels) and g_beat["template"] is None


def test_padding_does_not_change_real_frames(joint_run):
    """A mixed batch predicts each item as it would alone: the trunk is causal, padding sits after real frames."""
    from fdtools.sample import load_run

    joint = load_run(joint_run, head="biwi").joint_model
    torch.manual_seed(0)
    c_v, c_r = joint.head("biwi").config.n_channels, joint.head("beat").config.n_channels
    feats = torch.randn(3, 12, joint.trunk.audio_proj.in_features)
    t = torch.tensor([3, 7, 11])
    x_v, x_r = torch.randn(2, 12, c_v), torch.randn(1, 12, c_r)
    union = torch.tensor([0, 2, 1])
    tmpl = torch.zeros(2, c_v)
    mixed = joint.forward_mixed([("biwi", torch.tensor([0, 2]), x_v, tmpl), ("beat", torch.tensor([1]), x_r, None)], t, feats, union)
    alone = joint.forward_mixed([("beat", torch.tensor([0]), x_r[:, :7], None)], t[1:2], feats[1:2, :7], union[1:2])
    torch.testing.assert_close(mixed["beat"][:, :7], alone["beat"], atol=1e-5, rtol=1e-5)
    single = joint.head("biwi")(x_v[1:2], t[2:3], feats[2:3], torch.tensor([1]), tmpl[:1])  # local subject 1 = union row 1
    torch.testing.assert_close(mixed["biwi"][1:2], single, atol=1e-5, rtol=1e-5)


def test_training_writes_a_joint_run_whose_heads_share_the_trunk(joint_run, store):
    from fdtools.store import open_store

    records = read_metrics(joint_run)
    assert [r["epoch"] for r in records] == [0, 1]
    assert all(np.isfinite(r[k]) for r in records for k in ("train_loss", "val_loss", "val_loss_biwi", "val_loss_beat"))
    ckpt = load_checkpoint(joint_run / "last.pt")  # weights_only=True
    st = open_store(store)
    heads = ckpt["joint"]["heads"]
    assert heads["beat"]["data"]["channel_names"] == st["beat"].channel_names
    assert heads["biwi"]["data"]["n_channels"] == st["biwi"].n_channels and heads["biwi"]["pipeline"]["dataset"] == "biwi"
    assert ckpt["joint"]["union_subjects"] == [["biwi", s] for s in heads["biwi"]["data"]["train_subjects"]] + \
        [["beat", s] for s in heads["beat"]["data"]["train_subjects"]]
    model = ckpt["model"]
    torch.testing.assert_close(model["biwi.gru.weight_ih_l0"], model["beat.gru.weight_ih_l0"], rtol=0, atol=0)
    assert model["biwi.output.weight"].shape[0] == st["biwi"].n_channels and model["beat.output.weight"].shape[0] == st["beat"].n_channels
    # normalisation per head from its own training split
    assert model["beat.target_std"].shape == (st["beat"].n_channels,) and not torch.equal(model["beat.target_mean"], torch.zeros(st["beat"].n_channels))


def test_checkpoint_round_trip_and_resume(store, joint_run, tmp_path):
    from fdtools.sample import load_run
    from fdtools.train.loop import train

    run = load_run(joint_run, "last", head="beat")
    ckpt = load_checkpoint(joint_run / "last.pt")
    for key, value in run.joint_model.checkpoint_state().items():
        torch.testing.assert_close(value, ckpt["model"][key], rtol=0, atol=0, msg=key)
    # resuming continues exactly: 2 + 1 epochs equal 3 epochs
    train(joint_pipeline("train.epochs=3"), store, tmp_path / "full")
    train(joint_pipeline("train.epochs=2"), store, tmp_path / "part")
    train(joint_pipeline("train.epochs=3"), store, tmp_path / "part", resume=True)
    full, part = load_checkpoint(tmp_path / "full" / "last.pt"), load_checkpoint(tmp_path / "part" / "last.pt")
    for key, value in full["model"].items():
        torch.testing.assert_close(part["model"][key], value, rtol=0, atol=0, msg=key)
    assert [r["train_loss"] for r in read_metrics(tmp_path / "full")] == [r["train_loss"] for r in read_metrics(tmp_path / "part")]


def test_joint_training_follows_the_cosine_schedule(store, tmp_path):
    from fdtools.train.loop import scheduled_lr, train

    pipe = joint_pipeline("train.epochs=3", "train.lr_schedule=cosine")
    summary = train(pipe, store, tmp_path / "run")
    lrs = [r["lr"] for r in read_metrics(tmp_path / "run")]
    per_epoch = summary["global_step"] // 3
    assert lrs == pytest.approx([scheduled_lr(pipe.train, e * per_epoch + per_epoch - 1, 3 * per_epoch) for e in range(3)])
    assert lrs[0] > lrs[1] > lrs[2] > 0


def test_head_selection_gives_single_dataset_runs(joint_run, store):
    from fdtools.sample import load_run, run_heads
    from fdtools.store import open_store

    assert run_heads(joint_run) == ["biwi", "beat"]
    with pytest.raises(ConfigError, match="joint run with heads biwi, beat"):
        load_run(joint_run)
    with pytest.raises(ConfigError, match="no head 'vocaset'"):
        load_run(joint_run, head="vocaset")
    st = open_store(store)
    for name in ("biwi", "beat"):
        run = load_run(joint_run, head=name)
        ds = st[name]
        assert (run.kind, run.dataset, run.n_channels, run.fps) == (ds.kind, name, ds.n_channels, ds.fps / (2 if name == "beat" else 1))
        assert run.pipeline["dataset"] == name and "heads" not in run.pipeline and run.head == name
        seq = ds.sequence(ds.sequences[-1])
        frames = run.sample(seq.audio, num_samples=2, steps=4, seed=0)
        assert frames.shape[0] == 2 and frames.shape[2] == ds.n_channels and np.isfinite(frames).all()
    assert load_run(joint_run, head="beat").train_subjects == sorted({r["subject"] for r in [st["beat"].row(n) for n in st["beat"].splits["tiny"]["train"]]})


def test_cli_samples_one_head_or_all_heads(joint_run, store, tmp_path):
    import soundfile as sf
    from typer.testing import CliRunner

    from fdtools.cli import app
    from fdtools.store import open_store

    seq = open_store(store)["beat"].sequence(open_store(store)["beat"].sequences[-1])
    wav = tmp_path / "speech.wav"
    sf.write(wav, seq.audio, 16000)
    runner = CliRunner()
    one = runner.invoke(app, ["sample", str(joint_run), "--head", "beat", "--audio", str(wav), "--out", str(tmp_path / "one.zarr"), "--steps", "3"])
    assert one.exit_code == 0, one.output
    assert open_store(tmp_path / "one.zarr").datasets == ["beat"]
    every = runner.invoke(app, ["sample", str(joint_run), "--all-heads", "--audio", str(wav), "--out", str(tmp_path / "all.zarr"), "--steps", "3", "--json"])
    assert every.exit_code == 0, every.output
    out = open_store(tmp_path / "all.zarr")
    assert sorted(out.datasets) == ["beat", "biwi"] and out["biwi"].kind == "vertex" and out["beat"].kind == "rig"
    missing = runner.invoke(app, ["sample", str(joint_run), "--audio", str(wav), "--out", str(tmp_path / "none.zarr")])
    message = str(missing.exception) if missing.exception and not isinstance(missing.exception, SystemExit) else missing.output
    assert missing.exit_code != 0 and "--head" in message and not (tmp_path / "none.zarr").exists()
    alias = runner.invoke(app, ["sample", str(joint_run), "--dataset", "biwi", "--audio", str(wav), "--out", str(tmp_path / "alias.zarr"), "--steps", "3"])
    assert alias.exit_code == 0, alias.output
    assert open_store(tmp_path / "alias.zarr").datasets == ["biwi"]


def test_init_starts_a_new_head_from_the_joint_trunk(joint_run, store, tmp_path):
    from fdtools.train.init_from import init_trunk
    from fdtools.train.loop import Trainer, train

    single = ["model.feature_dim=16", "model.gru_dim=16", "model.gru_layers=2", "audio.options.dim=8", "diffusion.num_train_timesteps=20",
              "train.batch_size=4", "train.window_frames=24", "split.scheme=tiny", "train.epochs=1"]
    pipe = load_pipeline("beat-demo", single + ["model.noise_encoder=linear"])
    trainer = Trainer(pipe, store, tmp_path / "new")
    copied = init_trunk(trainer.model, joint_run)
    joint = load_checkpoint(joint_run / "best.pt")["model"]
    state = trainer.model.state_dict()
    assert copied["tensors"] > 0
    for key in ("gru.weight_ih_l0", "gru.weight_hh_l1", "audio_proj.weight", "time_embed.mlp.0.weight"):
        torch.testing.assert_close(state[key], joint[f"biwi.{key}"], rtol=0, atol=0, msg=key)
    assert not torch.equal(state["noise_encoder.weight"], joint["beat.noise_encoder.weight"])  # the head starts fresh
    summary = train(pipe, store, tmp_path / "fine", init=joint_run)
    assert summary["global_step"] > 0 and (tmp_path / "fine" / "last.pt").is_file()
    with pytest.raises(ConfigError, match="does not fit"):  # raw x_t into the GRU: another input width
        init_trunk(Trainer(load_pipeline("beat-demo", single), store, tmp_path / "raw").model, joint_run)


def test_all_heads_encode_each_clip_once_and_match_each_head_alone(joint_run, store, tmp_path, monkeypatch):
    from fdtools.model.facediffuser import FaceDiffuser
    from fdtools.sample import load_run
    from fdtools.sample.sources import ClipSource
    from fdtools.sample.to_store import sample_heads_to_store, sample_to_store
    from fdtools.store import open_store

    beat = open_store(store)["beat"]
    clips = [ClipSource(name=n, audio=beat.sequence(n).audio) for n in beat.sequences[:2]]
    calls = []
    original = FaceDiffuser.audio_front
    monkeypatch.setattr(FaceDiffuser, "audio_front", lambda self, audio: calls.append(audio.shape[-1]) or original(self, audio))
    first = load_run(joint_run, head="biwi")
    runs = [first, first.with_head("beat")]
    # 3 samples x every subject, 1 item per batch (a tiny memory budget): the encoder still runs once per clip
    reports = sample_heads_to_store(runs, clips, tmp_path / "all.zarr", conditions="all", num_samples=3, steps=3, memory_budget=1)
    assert len(calls) == len(clips)
    assert [r.dataset for r in reports] == ["biwi", "beat"] and all(len(r.sequences) == len(clips) * 3 * 2 for r in reports)
    together = open_store(tmp_path / "all.zarr")
    for run in runs:
        sample_to_store(run, clips, tmp_path / f"{run.head}.zarr", conditions="all", num_samples=3, steps=3)
        alone = open_store(tmp_path / f"{run.head}.zarr")[run.head]
        for name in alone.sequences:  # heads at 25 and 30 fps share the 50 Hz front end: cropped, not re-encoded
            np.testing.assert_allclose(together[run.head].sequence(name).frames, alone.sequence(name).frames, rtol=0, atol=1e-5)
    # a clip longer than one window: 3.2 s windows span the same audio at 25 and 30 fps, so each window is encoded once
    long = [ClipSource(name="long", audio=np.concatenate([c.audio for c in clips]))]
    calls.clear()
    sample_heads_to_store(runs, long, tmp_path / "long.zarr", num_samples=2, steps=3, window_seconds=3.0, memory_budget=1)
    assert len(calls) == 2
    for run in runs:
        sample_to_store(run, long, tmp_path / f"long-{run.head}.zarr", num_samples=2, steps=3, window_seconds=3.2)
        alone, together = open_store(tmp_path / f"long-{run.head}.zarr")[run.head], open_store(tmp_path / "long.zarr")[run.head]
        for name in alone.sequences:
            np.testing.assert_allclose(together.sequence(name).frames, alone.sequence(name).frames, rtol=0, atol=1e-5)
    calls.clear()  # runs loaded apart have encoders of their own: nothing is shared between them
    sample_heads_to_store([first, load_run(joint_run, head="beat")], clips, tmp_path / "apart.zarr", steps=3)
    assert len(calls) == 2 * len(clips)
    with pytest.raises(ConfigError, match="its own output dataset"):
        sample_heads_to_store(runs, clips, tmp_path / "same.zarr", datasets=["x", "x"], steps=3)


def test_evaluate_scores_every_head_on_its_own_protocol(joint_run, store, tmp_path):
    import json

    from typer.testing import CliRunner

    from fdtools.cli import app

    runner = CliRunner()
    result = runner.invoke(app, ["evaluate", str(joint_run), "--store", str(store), "--out", str(tmp_path / "eval"), "--steps", "3",
                                 "--no-controls", "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    assert sorted(summary["heads"]) == ["beat", "biwi"]
    assert (summary["heads"]["biwi"]["metric"], summary["heads"]["beat"]["metric"]) == ("LVE", "LBE")
    for head in ("biwi", "beat"):
        document = json.loads((tmp_path / "eval" / head / "metrics.json").read_text())
        assert document["dataset"] == head and document["split"]["scheme"] == "tiny" and document["split"]["members"]
        assert summary["heads"][head]["value"] == document["metrics"][summary["heads"][head]["metric"]]["value"]
    assert "| biwi |" in (tmp_path / "eval" / "metrics.md").read_text()
    one = runner.invoke(app, ["evaluate", str(joint_run), "--store", str(store), "--out", str(tmp_path / "one"), "--head", "beat", "--steps", "3",
                              "--no-controls", "--json"])
    assert one.exit_code == 0, one.output
    assert json.loads((tmp_path / "one" / "metrics.json").read_text())["dataset"] == "beat"
    refused = runner.invoke(app, ["evaluate", str(joint_run), "--store", str(store), "--out", str(tmp_path / "bad"),
                                  "--pred", str(tmp_path / "one" / "predictions.zarr")])
    assert refused.exit_code != 0 and "--head" in refused.output and not (tmp_path / "bad").exists()
