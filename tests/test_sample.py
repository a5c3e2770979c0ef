"""Sampling: the command, the prediction store, windowed = whole-clip sampling, batching, seeds,
samplers, streaming and every bad input the command must name."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.test_train import TINY, _build_store


def _audio(seconds: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * 16000)) / 16000
    return (0.3 * np.sin(2 * np.pi * 220 * t) * (1 + np.sin(2 * np.pi * 3 * t)) + 0.05 * rng.standard_normal(t.size)).astype(np.float32)


def _write_wav(path: Path, audio: np.ndarray, rate: int = 16000, channels: int = 1) -> Path:
    import soundfile as sf

    from fdtools.audio.io import resample

    data = resample(audio, 16000, rate)
    sf.write(str(path), np.stack([data] * channels, axis=1) if channels > 1 else data, rate)
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    from fdtools.pipeline import load_pipeline
    from fdtools.train.loop import train

    root = tmp_path_factory.mktemp("sample")
    rig_store = _build_store(root / "beat", "beat", subjects=2, sentences=3, seconds=2.0, vertices=None)
    vertex_store = _build_store(root / "biwi", "biwi", subjects=2, sentences=2, seconds=1.5, vertices=120)
    train(load_pipeline("beat-demo", TINY + ["split.scheme=tiny", "train.epochs=2"]), rig_store, root / "rig-run")
    train(load_pipeline("biwi-demo", TINY + ["split.scheme=tiny", "train.epochs=2"]), vertex_store, root / "vertex-run")
    return {"rig": root / "rig-run", "vertex": root / "vertex-run", "rig_store": rig_store, "vertex_store": vertex_store, "root": root}


@pytest.mark.parametrize("kind", ["vertex", "rig"])
def test_windowed_sampling_equals_whole_clip_sampling(runs, kind):
    """25 fps (two encoder frames per motion frame): equal. 30 fps: the encoder features are
    interpolated per window instead of over the whole clip, a sub-frame difference."""
    from fdtools.sample import load_run

    run = load_run(runs[kind])
    audio = _audio(3.3)
    whole = run.sample(audio, sampler="ddpm", steps=6, seed=3, window_seconds=60)
    windowed = run.sample(audio, sampler="ddpm", steps=6, seed=3, window_seconds=0.7)
    assert whole.shape == (1, int(3.3 * run.fps), run.n_channels)
    scale = float(whole.max() - whole.min())
    tolerance = 1e-5 if kind == "vertex" else 1e-2
    assert np.abs(windowed - whole).max() <= tolerance * scale
    velocity = np.abs(np.diff(windowed[0], axis=0)).max(axis=1)
    borders = np.arange(32, len(velocity), 32) - 1  # steps across window borders (0.7 s -> 32 frames)
    interior = np.delete(velocity, borders)
    assert velocity[borders].max() <= np.percentile(interior, 99) + 1e-6  # no seam


def test_seeds_samples_and_conditions(runs):
    from fdtools.sample import load_run

    run = load_run(runs["vertex"])
    audio = _audio(2.0)
    a = run.sample(audio, num_samples=3, sampler="ddim", steps=4, eta=0.0, seed=5)
    b = run.sample(audio, num_samples=3, sampler="ddim", steps=4, eta=0.0, seed=5)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a[0], a[1])  # different samples of the same audio
    # sample k of a batch equals sample 0 with seed + k: results do not depend on the batch layout
    alone = run.sample(audio, num_samples=1, sampler="ddim", steps=4, seed=6)
    np.testing.assert_allclose(alone[0], a[1], rtol=1e-5, atol=1e-6)
    both = run.sample_conditions(audio, subjects=run.train_subjects, num_samples=2, sampler="ddim", steps=4, seed=5)
    assert both.shape == (len(run.train_subjects), 2, a.shape[1], run.n_channels)
    own = run.sample(audio, subject=run.train_subjects[1], num_samples=2, sampler="ddim", steps=4, seed=5)
    np.testing.assert_allclose(both[1], own, rtol=1e-5, atol=1e-6)


def test_each_item_is_conditioned_on_its_own_subject(runs, tmp_path):
    """One face and shared noise: only the subject conditioning separates conditions, so they must differ,
    in a batch, alone and in a Test-B store; with per-condition noise, condition c's sample k has seed
    seed + c * K + k."""
    from fdtools.sample import ClipSource, load_run, sample_to_store
    from fdtools.store import open_store

    run = load_run(runs["vertex"])
    subjects = run.train_subjects
    assert len(subjects) >= 2 and run.model.config.uses_style
    audio = _audio(1.5, seed=4)
    face = run.templates[subjects[0]]
    options = dict(sampler="ddim", steps=3, eta=0.0, seed=11, template=face)
    batch = run.sample_conditions(audio, subjects=subjects, num_samples=1, **options)
    alone = [run.sample(audio, subject=s, num_samples=1, **options)[0] for s in subjects]
    scale = float(np.abs(batch).max())
    for i, s in enumerate(subjects):
        np.testing.assert_allclose(batch[i, 0], alone[i], rtol=1e-5, atol=1e-6 * scale, err_msg=s)
    motion = float(np.abs(alone[0] - face.reshape(1, -1)).max())
    assert np.abs(alone[0] - alone[1]).max() > 1e-2 * motion  # the condition changes the motion
    sample_to_store(run, [ClipSource("clip", audio)], tmp_path / "b.zarr", conditions="all", **options)
    stored = open_store(tmp_path / "b.zarr")["biwi"]
    for i, s in enumerate(subjects):
        np.testing.assert_allclose(stored.sequence(f"clip@{s}#0").frames, alone[i], rtol=1e-5, atol=1e-6 * scale, err_msg=s)
    # the reference's fresh noise per condition (sample.condition_noise: per_condition)
    run.checkpoint["pipeline"]["sample"]["condition_noise"] = "per_condition"
    fresh = run.sample_conditions(audio, subjects=subjects, num_samples=2, **options)
    for c, s in enumerate(subjects):
        for k in range(2):
            own = run.sample(audio, subject=s, num_samples=1, **{**options, "seed": options["seed"] + 2 * c + k})[0]
            np.testing.assert_allclose(fresh[c, k], own, rtol=1e-5, atol=1e-6 * scale, err_msg=f"{s}#{k}")
    report = sample_to_store(run, [ClipSource("clip", audio)], tmp_path / "f.zarr", conditions="all", num_samples=2, **options)
    assert [r["name"] for r in report.sequences] == [f"clip@{s}#{k}" for s in subjects for k in range(2)]
    seeds = {n: open_store(tmp_path / "f.zarr")["biwi"].row(n)["notes"]["sampling"]["seed"] for n in open_store(tmp_path / "f.zarr")["biwi"].sequences}
    assert seeds == {f"clip@{s}#{k}": options["seed"] + 2 * c + k for c, s in enumerate(subjects) for k in range(2)}


def test_audio_is_encoded_once_per_window_not_per_step(runs):
    from fdtools.sample import load_run

    run = load_run(runs["rig"])
    calls = []
    original = run.model.audio_encoder.frontend
    run.model.audio_encoder.frontend = lambda x: calls.append(1) or original(x)
    run.sample(_audio(2.0), sampler="ddpm", steps=10, num_samples=2)
    assert len(calls) == 1


def test_cli_writes_a_valid_prediction_store(runs, tmp_path):
    from typer.testing import CliRunner

    from fdtools.cli import app
    from fdtools.store import open_store
    from fdtools.store.validate import validate_store

    clips = tmp_path / "clips"
    clips.mkdir()
    _write_wav(clips / "hello.wav", _audio(1.6, 1), rate=44100, channels=2)  # any rate, any channel count
    _write_wav(clips / "world.flac", _audio(1.2, 2), rate=22050)
    out = tmp_path / "pred.zarr"
    runner = CliRunner()
    result = runner.invoke(app, ["sample", str(runs["vertex"]), "--audio", str(clips), "--out", str(out), "--all-subjects",
                                 "--num-samples", "2", "--sampler", "ddim", "--steps", "3", "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["n_sequences"] == 2 * 2 * 2
    assert validate_store(out) == []
    ds = open_store(out)["biwi"]
    assert ds.kind == "vertex" and ds.faces is not None and "lips" in ds.regions
    names = ds.sequences
    assert "hello@F1#0" in names or any(n.startswith("hello@") and n.endswith("#1") for n in names)
    row = ds.row(names[0])
    sampling = row["notes"]["sampling"]
    for key in ("run", "checkpoint_sha256", "config_hash", "sampler", "steps", "seed", "condition", "fdtools_version", "source"):
        assert key in sampling
    seq = ds.sequence(names[0])
    assert seq.frames.shape == (int(1.6 * ds.fps), ds.n_channels) and seq.audio.size > 0
    assert seq.template is not None
    # re-running refuses, --append adds, --overwrite replaces
    again = ["sample", str(runs["vertex"]), "--audio", str(clips / "hello.wav"), "--out", str(out), "--steps", "2", "--sampler", "ddim"]
    refused = runner.invoke(app, again)
    assert refused.exit_code != 0 and "--overwrite" in str(refused.exception) + refused.output
    dup = runner.invoke(app, again + ["--append"])
    assert dup.exit_code != 0  # hello@<default>#0 exists already
    assert open_store(out)["biwi"].sequences == names  # nothing was changed by the failures
    added = runner.invoke(app, again + ["--append", "--seed", "9", "--dataset-name", "biwi", "--num-samples", "3"])
    assert added.exit_code != 0  # #0 collides again
    replaced = runner.invoke(app, again + ["--overwrite"])
    assert replaced.exit_code == 0, replaced.output
    assert len(open_store(out)["biwi"].sequences) == 1


def test_append_adds_sequences(runs, tmp_path):
    from fdtools.sample import ClipSource, load_run, sample_to_store
    from fdtools.store import open_store

    run = load_run(runs["rig"])
    out = tmp_path / "pred.zarr"
    sample_to_store(run, [ClipSource("a", _audio(1.0))], out, steps=2)
    sample_to_store(run, [ClipSource("b", _audio(1.0, 3))], out, steps=2, append=True)
    ds = open_store(out)["beat"]
    assert ds.sequences == [f"a@{run.default_subject}#0", f"b@{run.default_subject}#0"]
    assert ds.channel_names == run.channel_names and ds.kind == "rig"


def test_append_refuses_to_drop_splits_and_features(runs, tmp_path):
    from fdtools.errors import StoreError
    from fdtools.sample import ClipSource, load_run, sample_to_store
    from fdtools.store import open_store

    import shutil

    run = load_run(runs["rig"])
    out = tmp_path / "gt.zarr"
    shutil.copytree(runs["rig_store"], out)  # ground truth with splits: the dataset sampling appends to
    ds = open_store(out, mode="r+")["beat"]
    ds.write_features("enc", [(name, np.zeros((3, 2), np.float32)) for name in ds.sequences])
    before = (ds.splits, ds.sequences)
    assert before[0]
    with pytest.raises(StoreError, match=r"beat: has split scheme\(s\) .* and cached features .*enc.*, which --append would drop"):
        sample_to_store(run, [ClipSource("b", _audio(1.0, 3))], out, steps=2, append=True)
    after = open_store(out)["beat"]
    assert (after.splits, after.sequences) == before and "enc" in after.feature_keys


@pytest.mark.parametrize("eta", [float("inf"), float("nan"), -0.5])
def test_eta_that_is_not_a_finite_noise_scale_is_refused(runs, eta):
    from fdtools.errors import ConfigError
    from fdtools.sample import load_run
    from fdtools.sample.engine import SamplerSettings

    with pytest.raises(ConfigError, match="--eta must be a finite number >= 0"):
        SamplerSettings.resolve(load_run(runs["rig"]), "ddim", 2, eta)


def test_checkpoint_with_nan_weights_is_refused(runs, tmp_path):
    import shutil

    import torch

    from fdtools.errors import FormatError
    from fdtools.sample import load_run

    run_dir = Path(shutil.copytree(runs["rig"], tmp_path / "run"))
    for name in ("best.pt", "last.pt"):
        ckpt = torch.load(run_dir / name, weights_only=True)
        key = next(k for k, v in ckpt["model"].items() if v.is_floating_point())
        ckpt["model"][key].view(-1)[0] = float("nan")
        torch.save(ckpt, run_dir / name)
    with pytest.raises(FormatError, match=rf"best.pt: weight .* holds 1 NaN/Inf value"):
        load_run(run_dir)


def test_store_sources_test_b_and_template(runs, tmp_path):
    from fdtools.formats.meshes import write_obj
    from fdtools.sample import ClipSource, load_run, load_template, sample_to_store
    from fdtools.store import open_store

    run = load_run(runs["vertex"])
    gt = open_store(runs["vertex_store"])["biwi"]
    test_name = gt.splits["tiny"]["test"][0]
    report = sample_to_store(run, [ClipSource.from_store_sequence(gt, test_name)], tmp_path / "b.zarr", conditions="all", steps=2)
    pred = open_store(tmp_path / "b.zarr")["biwi"]
    assert len(pred.sequences) == len(run.train_subjects) == len(report.sequences)
    for name in pred.sequences:
        row = pred.row(name)
        assert row["subject"] == gt.row(test_name)["subject"] and row["frame_count"] == gt.row(test_name)["frame_count"]
        assert row["notes"]["sampling"]["source"]["sequence"] == test_name
    np.testing.assert_array_equal(pred.templates[gt.row(test_name)["subject"]], gt.sequence(test_name).template)
    # a new face from an OBJ file
    face = run.templates[run.train_subjects[0]] * 1.1
    write_obj(tmp_path / "new.obj", face, run.faces)
    sample_to_store(run, [ClipSource("x", _audio(1.0))], tmp_path / "t.zarr", template=load_template(tmp_path / "new.obj"),
                    template_name="new", steps=2)
    assert open_store(tmp_path / "t.zarr")["biwi"].row(f"x@{run.default_subject}#0")["subject"] == "new"


def test_long_clips_stream_into_the_store(runs, tmp_path):
    from fdtools.sample import ClipSource, load_run, sample_to_store
    from fdtools.store import open_store

    run = load_run(runs["vertex"])
    audio = _audio(6.0)
    direct = run.sample(audio, sampler="ddim", steps=2, seed=0)[0]
    sample_to_store(run, [ClipSource("long", audio)], tmp_path / "l.zarr", sampler="ddim", steps=2, window_seconds=1.0,
                    memory_budget=1024)  # forces window-by-window writing
    stored = open_store(tmp_path / "l.zarr")["biwi"].sequence(f"long@{run.default_subject}#0").frames
    np.testing.assert_allclose(stored, direct, rtol=1e-4, atol=1e-5)


def test_streaming_api_matches_offline(runs):
    from fdtools.sample import load_run

    run = load_run(runs["rig"])
    audio = _audio(3.0)
    offline = run.sample(audio, sampler="ddim", steps=3, seed=1)[0]
    stream = run.stream(sampler="ddim", steps=3, seed=1, window_seconds=0.6, context_seconds=0.3)
    parts = [stream.feed(audio[i:i + 1234]) for i in range(0, audio.size, 1234)]
    parts.append(stream.finish())
    frames = np.concatenate([p for p in parts if len(p)])
    assert frames.shape == offline.shape
    np.testing.assert_allclose(frames, offline, rtol=1e-3, atol=1e-3 * float(np.abs(offline).max()))
    assert stream.latency_seconds > 0


@pytest.mark.parametrize("case", ["silent", "short", "empty", "unreadable", "subject", "no_checkpoint", "template", "version", "encoder"])
def test_bad_input_is_one_line_and_writes_nothing(runs, tmp_path, case):
    import shutil

    import torch
    from typer.testing import CliRunner

    from fdtools.cli import app

    run_dir = runs["vertex"]
    wav = _write_wav(tmp_path / "ok.wav", _audio(1.0))
    args = ["sample", str(run_dir), "--audio", str(wav), "--out", str(tmp_path / "out.zarr"), "--steps", "2"]
    expect = {"silent": "silent", "short": "too short", "empty": "no samples", "unreadable": "unreadable", "subject": "valid:",
              "no_checkpoint": "no checkpoint", "template": "vertices", "version": "newer", "encoder": "encoder"}[case]
    if case == "silent":
        _write_wav(wav, np.zeros(16000, np.float32))
    elif case == "short":
        _write_wav(wav, _audio(0.05))
    elif case == "empty":
        _write_wav(wav, np.zeros(0, np.float32))
    elif case == "unreadable":
        wav.write_bytes(b"RIFF not really a wav file")
    elif case == "subject":
        args += ["--subject", "nobody"]
    elif case == "no_checkpoint":
        (tmp_path / "empty_run").mkdir()
        args[1] = str(tmp_path / "empty_run")
    elif case == "template":
        from fdtools.formats.meshes import write_obj

        write_obj(tmp_path / "bad.obj", np.zeros((7, 3), np.float32))
        args += ["--template", str(tmp_path / "bad.obj")]
    elif case in ("version", "encoder"):
        copy = tmp_path / "run"
        shutil.copytree(run_dir, copy)
        ckpt = torch.load(copy / "best.pt", weights_only=True)
        if case == "version":
            ckpt["version"] = 99
        else:
            ckpt["encoder"]["spec"] = f"hubert:{tmp_path / 'missing-hubert'}"
        torch.save(ckpt, copy / "best.pt")
        torch.save(ckpt, copy / "last.pt")
        args[1] = str(copy)
    result = CliRunner().invoke(app, args)
    assert result.exit_code != 0
    message = str(result.exception) if result.exception and not isinstance(result.exception, SystemExit) else result.output
    assert expect in message, message
    assert "\n" not in message.strip()
    assert not (tmp_path / "out.zarr").exists()


def test_dpm_solver_from_diffusers_on_the_run_schedule(runs):
    pytest.importorskip("diffusers")
    from fdtools.sample import load_run

    run = load_run(runs["vertex"])
    audio = _audio(2.5)
    whole = run.sample(audio, sampler="dpmpp", steps=5, window_seconds=60)
    windowed = run.sample(audio, sampler="dpmpp", steps=5, window_seconds=0.7)  # a fresh solver history per window
    assert whole.shape == (1, int(2.5 * run.fps), run.n_channels) and np.isfinite(whole).all()
    np.testing.assert_allclose(windowed, whole, rtol=1e-4, atol=1e-5 * float(np.abs(whole).max()))
    # one step of DPM-Solver++ from x_T with an x0-predictor returns that prediction: compare with DDIM-1
    np.testing.assert_allclose(run.sample(audio, sampler="dpmpp", steps=1), run.sample(audio, sampler="ddim", steps=1), rtol=1e-4, atol=1e-5)


def test_store_sources_are_sampled_at_the_run_fps(runs, tmp_path):
    """A 60 fps BEAT take sampled by a 30 fps run gets the frames training would keep (every 2nd)."""
    from fdtools.sample import ClipSource, load_run, sample_to_store
    from fdtools.store import open_store

    run = load_run(runs["rig"])
    gt = open_store(runs["rig_store"])["beat"]
    name = gt.sequences[0]
    assert gt.fps == 2 * run.fps
    sample_to_store(run, [ClipSource.from_store_sequence(gt, name)], tmp_path / "p.zarr", steps=2)
    pred = open_store(tmp_path / "p.zarr")["beat"]
    row = pred.row(pred.sequences[0])
    assert row["frame_count"] == len(gt.sequence(name).frames[::2]) and row["fps"] == run.fps
    assert abs(row["frame_count"] / row["fps"] - row["audio_count"] / 16000) < 1 / run.fps


def test_sampling_estimate_counts_the_work_exactly(runs, tmp_path):
    from fdtools.sample import load_run
    from fdtools.sample.estimate import estimate_sampling

    run = load_run(runs["vertex"])
    wav = _write_wav(tmp_path / "clip.wav", _audio(1.6, 3))
    estimate = estimate_sampling([run], [wav], conditions="all", num_samples=2, sampler="ddim", steps=3, calibrate=False)
    n_items, n_frames = len(run.train_subjects) * 2, int(1.6 * run.fps)
    assert estimate.sequences == n_items and estimate.frames == n_items * n_frames and estimate.steps == 3
    assert estimate.frame_steps == 3 * n_items * n_frames and estimate.seconds is None
    assert estimate.output_bytes == n_items * (n_frames * run.n_channels * 4 + int(1.6 * 16000) * 4)
    assert estimate.memory_bytes > sum(p.numel() * 4 for p in run.model.parameters())
    assert estimate.describe().startswith("sampling 1 clip(s), 1.6 s of audio -> 4 sequence(s)")


def test_a_long_sampling_job_is_timed_and_needs_yes(runs, tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from fdtools.cli import app
    from fdtools.sample import estimate as estimate_module

    monkeypatch.setattr(estimate_module, "CALIBRATE_ABOVE", 0)  # time even this tiny job
    monkeypatch.setattr(estimate_module, "CONFIRM_SECONDS", 0.0)  # and call it long
    wav = _write_wav(tmp_path / "clip.wav", _audio(1.2, 4))
    args = ["sample", str(runs["rig"]), "--audio", str(wav), "--out", str(tmp_path / "p.zarr"), "--sampler", "ddim", "--steps", "2", "-k", "2"]
    refused = CliRunner().invoke(app, args)
    assert refused.exit_code != 0 and "pass --yes to start it" in str(refused.exception) and "measured on this machine" in str(refused.exception)
    assert not (tmp_path / "p.zarr").exists()
    done = CliRunner().invoke(app, [*args, "--yes", "--json"])
    assert done.exit_code == 0, done.output
    estimate = json.loads(done.stdout)["estimate"]
    assert estimate["sequences"] == 2 and estimate["seconds"] > 0 and estimate["seconds_per_frame_step"] > 0
