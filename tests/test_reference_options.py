"""The reference behaviours as named options (issue 11): rig audio path, one-hot subject order,
validation of unseen subjects, min-max normalisation, sampling defaults, the beat-clip split and
Multiface's global min-max scaling."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import torch

from fdtools.audio.encoders import get_encoder
from fdtools.errors import ConfigError, SplitError
from fdtools.model.config import ModelConfig
from fdtools.model.facediffuser import FaceDiffuser
from fdtools.pipeline import SampleConfig, load_pipeline
from fdtools.splits import make_split
from fdtools.splits import protocols as P
from fdtools.splits.seeded import reference_beat_emotion
from fdtools.train.subjects import order_training_subjects, validation_conditions
from tests.test_splits import beat_table, biwi_table, multiface_table, vocaset_table


def _rig_model(**cfg) -> FaceDiffuser:
    torch.manual_seed(0)
    return FaceDiffuser(ModelConfig(kind="rig", audio_dim=768, audio_frames_per_frame=2, dropout=0.0, **cfg), get_encoder("logmel", dim=8))


# -- model.audio_path ----------------------------------------------------------------------------------


def test_raw_audio_path_reproduces_the_reference_gru_inputs():
    beat = _rig_model(feature_dim=256, gru_dim=256, n_channels=51, audio_path="raw", timestep_embedding="onehot", diffusion_steps=1000)
    assert beat.gru.input_size == 1843 and beat.fusion_norm.normalized_shape == (1843,)  # FaceDiffBeat
    assert isinstance(beat.audio_proj, torch.nn.Identity)
    damm = _rig_model(feature_dim=512, gru_dim=512, gru_layers=4, n_channels=192, audio_path="raw", fusion_norm=False)
    assert damm.gru.input_size == 2240  # FaceDiffDamm: 1536 + 192 + 512
    projected = _rig_model(feature_dim=256, gru_dim=256, n_channels=51)
    assert projected.gru.input_size == 256 + 51 + 256 and isinstance(projected.audio_proj, torch.nn.Linear)


def test_raw_audio_path_feeds_the_features_unchanged():
    model = _rig_model(feature_dim=16, gru_dim=16, n_channels=5, audio_path="raw", output_init="default").eval()
    x_t, t = torch.randn(2, 6, 5), torch.tensor([3, 7])
    audio = torch.randn(2, 6, 1536)
    out = model(x_t, t, audio)
    assert out.shape == (2, 6, 5)
    changed = audio.clone()
    changed[:, :, 1000] += 5.0  # a single raw feature channel reaches the GRU directly
    assert not torch.allclose(model(x_t, t, changed), out)
    with pytest.raises(ConfigError, match="audio_path"):
        ModelConfig(audio_path="bottleneck")


def test_paper_rig_pipelines_use_the_raw_path_and_fast_variants_project():
    assert load_pipeline("beat").model.audio_path == "raw" and load_pipeline("uudamm").model.audio_path == "raw"
    assert load_pipeline("beat-fast").model.audio_path == "project" and load_pipeline("biwi").model.audio_path == "project"


# -- train.subject_order --------------------------------------------------------------------------------


def test_schemes_record_the_listed_training_subject_order():
    multiface = make_split(multiface_table(), "multiface")
    ids = [P.MULTIFACE_ENTITIES[i - 1] for i in P.MULTIFACE_SEEN_IDS]
    assert multiface.notes["train_subjects"] == ids  # FaceDiffuser ids 2 3 6 7 9 10 11 12 13, in that order
    assert multiface.notes["train_subjects"] != sorted(ids)
    vocaset = make_split(vocaset_table(), "vocaset")
    assert vocaset.notes["train_subjects"] == list(P.VOCASET_TRAIN_SUBJECTS) != sorted(P.VOCASET_TRAIN_SUBJECTS)
    biwi = make_split(biwi_table(), "biwi", params={"seen_subjects": "M3,F2,F4"})
    assert biwi.notes["train_subjects"] == ["M3", "F2", "F4"]


def test_listed_order_comes_from_the_stored_split_record():
    info = {"params": {"scheme": "multiface", "notes": {"train_subjects": ["3", "10", "2"]}}}
    assert order_training_subjects(["10", "2", "3"], info, "sorted") == ["10", "2", "3"]
    assert order_training_subjects(["10", "2", "3", "7"], info, "listed") == ["3", "10", "2", "7"]  # unlisted ones follow, sorted
    warnings: list[str] = []
    assert order_training_subjects(["b", "a"], {"params": {"scheme": "random"}}, "listed", warnings.append) == ["a", "b"]
    assert warnings and "falls back to sorted" in warnings[0]
    with pytest.raises(ConfigError):
        load_pipeline("biwi-demo", ["train.subject_order=alphabetical"])


# -- train.val_unseen_conditions ---------------------------------------------------------------------------


def test_unseen_validation_items_are_scored_under_every_condition_once_in_total():
    subject, seen = torch.tensor([1, 0, 0]), torch.tensor([True, False, True])
    one = list(validation_conditions(subject, seen, 3, all_conditions=False))
    assert len(one) == 1 and one[0][1] == [1.0, 1.0, 1.0]
    passes = list(validation_conditions(subject, seen, 3, all_conditions=True))
    assert [p[0].tolist() for p in passes] == [[1, 0, 0], [1, 1, 0], [1, 2, 0]]
    weights = np.array([p[1] for p in passes])
    np.testing.assert_allclose(weights.sum(axis=0), [1.0, 1.0, 1.0])  # every item counts once
    np.testing.assert_allclose(weights[:, 1], [1 / 3] * 3)
    assert len(list(validation_conditions(subject, torch.tensor([True] * 3), 3, all_conditions=True))) == 1


@pytest.mark.slow
def test_training_with_reference_subject_options(tmp_path):
    from fdtools.ingest import ingest
    from fdtools.store import open_store
    from fdtools.synth import get_synth
    from fdtools.train import train
    from fdtools.train.loop import Trainer

    write, _ = get_synth("biwi")
    write(tmp_path / "src", seed=0, subjects=3, sentences=2, seconds=1.5, vertices=60)
    ingest("biwi", tmp_path / "src", tmp_path / "s.zarr", options={"vertices": 60})
    ds = open_store(tmp_path / "s.zarr", mode="r+")["biwi"]
    by_subject: dict[str, list[str]] = {}
    for name in ds.sequences:
        by_subject.setdefault(ds.row(name)["subject"], []).append(name)
    subjects = sorted(by_subject)
    listed = [subjects[1], subjects[0]]  # not sorted
    ds.write_split("ref", {"train": by_subject[subjects[0]] + by_subject[subjects[1]], "val": by_subject[subjects[2]]},
                   params={"scheme": "ref", "notes": {"train_subjects": listed}})
    tiny = ["model.feature_dim=16", "model.gru_dim=16", "audio.options.dim=8", "diffusion.num_train_timesteps=10", "train.batch_size=2",
            "train.window_frames=20", "train.epochs=1", "split.scheme=ref", "split.test=null"]
    pipe = load_pipeline("biwi-demo", tiny + ["train.subject_order=listed", "train.val_unseen_conditions=all"])
    trainer = Trainer(pipe, tmp_path / "s.zarr", tmp_path / "run")
    assert trainer.train_subjects == listed
    torch.nn.init.normal_(trainer.model.output.weight, std=0.5)  # zero-initialised, the output would ignore the style
    all_loss = trainer.validate()
    # the "all" loss is the mean of the losses under each single condition
    per_condition = []
    for s in listed:
        single = Trainer(load_pipeline("biwi-demo", tiny + ["train.subject_order=listed", f"train.unseen_subject={s}"]), tmp_path / "s.zarr", tmp_path / "r2")
        single.model.load_state_dict(trainer.model.state_dict())
        per_condition.append(single.validate())
    assert all_loss == pytest.approx(float(np.mean(per_condition)), rel=1e-5)
    assert per_condition[0] != pytest.approx(per_condition[1])
    summary = train(pipe, tmp_path / "s.zarr", tmp_path / "run")
    assert summary["global_step"] >= 1


# -- model.normalize: minmax --------------------------------------------------------------------------------


def test_minmax_normalisation_maps_the_training_range_to_minus_one_one():
    from fdtools.train.loop import normalization_stats

    class _Stats:
        name, n_channels = "toy", 3
        stats = {"mean": [0, 0, 0], "std": [1, 1, 1], "min": [-2.0, 0.0, 5.0], "max": [2.0, 10.0, 5.0]}

    mid, half = normalization_stats(_Stats(), "absolute", "minmax", 0.05)
    x = np.array([[-2.0, 0.0, 5.0], [2.0, 10.0, 5.0]])
    np.testing.assert_allclose((x - mid) / half, [[-1, -1, 0], [1, 1, 0]])  # a constant channel keeps scale 1
    assert load_pipeline("uudamm").model.normalize == "minmax"


# -- sampling defaults ------------------------------------------------------------------------------------------


def test_sampling_options_are_named_and_checked():
    assert SampleConfig().checkpoint == "best" and SampleConfig().frame_count == "duration"
    paper = load_pipeline("biwi").sample
    assert (paper.checkpoint, paper.frame_count) == ("last", "reference")
    with pytest.raises(ConfigError, match="checkpoint"):
        SampleConfig(checkpoint="first")
    with pytest.raises(ConfigError, match="frame_count"):
        load_pipeline("biwi", ["sample.frame_count=exact"])
    # "off" is a word on the command line, not YAML 1.1's false
    assert load_pipeline("biwi-fast", ["train.amp=off"]).train.amp == "off"
    assert load_pipeline("biwi-fast", ["model.fusion_norm=false"]).model.fusion_norm is False


def test_paper_pipelines_train_like_the_reference():
    for name in ("biwi", "vocaset", "multiface", "beat", "uudamm"):
        pipe = load_pipeline(name)
        assert pipe.train.amp == "off" and pipe.train.batch_size == 1 and pipe.train.windows_per_take == "one"
        assert pipe.sample.checkpoint == "last" and pipe.sample.scheduler == "ddpm" and pipe.sample.steps is None
    for name in ("biwi", "vocaset", "multiface"):
        pipe = load_pipeline(name)
        assert pipe.train.subject_order == "listed" and pipe.train.val_unseen_conditions == "all" and pipe.train.window_frames is None


# -- beat-clip ----------------------------------------------------------------------------------------------------


def test_beat_clip_is_the_reference_clip_level_split():
    from sklearn.model_selection import train_test_split

    table = pd.concat([beat_table(speakers=(1, 2, 4, 6, 8), seconds=35.0)], ignore_index=True)
    result = make_split(table, "beat-clip")
    assert result.seed == 42
    members = [m for split in result.splits.values() for m in split]
    assert len(members) == 4 * 118 * 3  # 35 s takes: three 10 s clips, the 5 s tail dropped; speaker 1 and conversations excluded
    assert all(m.split("_")[0] in {"2", "4", "6", "8"} and m.split("_")[2] == "0" for m in members)
    assert {m.split("@")[1] for m in members} == {"0:10", "10:20", "20:30"}
    counts = result.counts()
    assert counts["test"] == pytest.approx(0.1 * len(members), abs=1) and counts["val"] == pytest.approx(0.1 * len(members), abs=2)
    takes = {split: {m.split("@")[0] for m in ms} for split, ms in result.splits.items()}
    assert takes["train"] & takes["test"]  # clip level: takes are shared between splits, as the reference
    # the same two stratified train_test_split calls, random_state 42
    clips = sorted(members, key=lambda m: (int(m.split("_")[0]), int(m.split("_")[3]), m))
    labels = [f"{reference_beat_emotion(int(c.split('_')[3]))}_{c.split('_')[0]}" for c in clips]
    rest, test, rest_labels, _ = train_test_split(clips, labels, test_size=0.1, stratify=labels, random_state=42)
    assert sorted(test) == sorted(result.splits["test"])
    assert sorted(train_test_split(rest, test_size=1 / 9, stratify=rest_labels, random_state=42)[1]) == sorted(result.splits["val"])
    assert make_split(table, "beat-clip").splits == result.splits
    assert make_split(table, "beat-clip", seed=7).splits != result.splits


def test_beat_clip_reference_emotions_and_errors():
    assert reference_beat_emotion(65) == "happiness" and reference_beat_emotion(72) == "neutral"  # the reference's off-by-one
    assert reference_beat_emotion(118) == "neutral" and reference_beat_emotion(117) == "disgust"
    with pytest.raises(SplitError, match="no 10 s clip"):
        make_split(beat_table(speakers=(2,), seconds=5.0), "beat-clip")
    assert load_pipeline("beat").split.scheme == "beat-clip" and load_pipeline("beat-fast").split.scheme == "beat-take"


# -- Multiface global min-max ------------------------------------------------------------------------------------


def test_multiface_facediffuser_minmax_option(tmp_path):
    from fdtools.formats.multiface import FACEDIFFUSER_MINMAX, facediffuser_minmax
    from fdtools.ingest import ingest
    from fdtools.store import open_store
    from fdtools.synth import get_synth

    lo, hi = np.array(FACEDIFFUSER_MINMAX["min"]), np.array(FACEDIFFUSER_MINMAX["max"])
    np.testing.assert_allclose(facediffuser_minmax(np.stack([lo, hi, (lo + hi) / 2])), [[-1] * 3, [1] * 3, [0] * 3], atol=1e-6)
    write, _ = get_synth("multiface")
    write(tmp_path / "src", seed=0, subjects=1, sentences=1, seconds=1.0, vertices=200)
    ingest("multiface", tmp_path / "src", tmp_path / "raw.zarr", options={"vertices": 200})
    ingest("multiface", tmp_path / "src", tmp_path / "mm.zarr", options={"vertices": 200, "normalize": "facediffuser_minmax"})
    raw, scaled = open_store(tmp_path / "raw.zarr")["multiface"], open_store(tmp_path / "mm.zarr")["multiface"]
    name = raw.sequences[0]
    expected = facediffuser_minmax(raw.sequence(name).frames.reshape(-1, 200, 3)).reshape(-1, 600)
    np.testing.assert_allclose(scaled.sequence(name).frames, expected, atol=1e-5)
    np.testing.assert_allclose(scaled.sequence(name).template, facediffuser_minmax(raw.sequence(name).template), atol=1e-5)
    assert scaled.units == "minmax [-1, 1]" and scaled.normalization["recipe"] == "facediffuser_multiface"
    assert load_pipeline("multiface").ingest["options"]["normalize"] == "facediffuser_minmax"


# -- end to end -------------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_reference_configured_rig_run_trains_and_samples(tmp_path):
    """B-FaceDiffuser with the reference switches: raw audio path, one-hot t, minmax targets, batch 1
    whole sequences, fp32; sampling then takes the last checkpoint and int(N/16000*fps) - 1 frames."""
    from fdtools.sample import load_run
    from fdtools.train import train
    from tests.test_train import TINY, _build_store

    store = _build_store(tmp_path, "beat", subjects=2, sentences=3, seconds=2.0, vertices=None)
    reference = ["model.audio_path=raw", "model.timestep_embedding=onehot", "model.normalize=minmax", "model.output_init=default",
                 "train.batch_size=1", "train.window_frames=null", "train.windows_per_take=one", "train.amp=off",
                 "sample.checkpoint=last", "sample.frame_count=reference"]
    pipe = load_pipeline("beat-demo", TINY + ["split.scheme=tiny", "train.epochs=2", *reference])
    summary = train(pipe, store, tmp_path / "run")
    n_train = 4  # 6 takes, first and last held out; one optimiser step per whole take per epoch
    assert summary["global_step"] == 2 * n_train
    run = load_run(tmp_path / "run")
    assert run.path.name == "last.pt" and run.model.gru.input_size == 2 * 8 + 51 + 16  # k * Da + C + L, no projection
    audio = (0.3 * np.sin(np.arange(16000) * 2 * np.pi * 220 / 16000)).astype(np.float32)
    frames = run.sample(audio, sampler="ddpm", steps=3, seed=0)
    assert frames.shape[1] == int(1.0 * run.fps) - 1  # predict.py's frame count
    assert np.isfinite(frames).all()
