"""Pipeline files: schema validation, bundled recipes, command-line overrides, clear errors."""

from __future__ import annotations

import pytest

from fdtools.errors import ConfigError, SourceNotFoundError
from fdtools.pipeline import apply_overrides, bundled_pipelines, load_pipeline, parse_override, pipeline_from_dict

PAPER = {"biwi": (512, 512, 500), "vocaset": (256, 256, 1000), "multiface": (256, 256, 1000), "beat": (256, 256, 1000), "uudamm": (512, 1024, 1000)}


def test_every_bundled_pipeline_validates_and_resolves():
    names = bundled_pipelines()
    assert set(PAPER) | {"biwi-demo", "beat-demo"} <= set(names)
    for name in names:
        pipe = load_pipeline(name)
        assert pipe.name == name and pipe.split.scheme
        assert pipe.diffusion["prediction_type"] == "sample"


@pytest.mark.parametrize("name", sorted(PAPER))
def test_paper_hyper_parameters(name):
    pipe = load_pipeline(name)
    feature_dim, gru_dim, steps = PAPER[name]
    assert (pipe.model.feature_dim, pipe.model.gru_dim, pipe.diffusion["num_train_timesteps"]) == (feature_dim, gru_dim, steps)
    assert pipe.train.lr == pytest.approx(1e-4) and pipe.model.dropout == pytest.approx(0.3)
    assert pipe.audio.encoder == "hubert:facebook/hubert-base-ls960" and pipe.audio.options["freeze"] == "paper"
    assert pipe.model.gru_layers == (4 if name == "uudamm" else 2)


def test_overrides_are_parsed_as_yaml_scalars():
    pipe = load_pipeline("beat-demo", ["model.gru_dim=32", "train.epochs=3", "train.window_frames=null", "train.lr=1e-3",
                                       "audio.encoder=hubert:/models/tiny", "model.fusion_norm=false"])
    assert pipe.model.gru_dim == 32 and pipe.train.epochs == 3 and pipe.train.window_frames is None
    assert pipe.train.lr == pytest.approx(1e-3) and pipe.model.fusion_norm is False
    assert pipe.audio.encoder == "hubert:/models/tiny"
    assert parse_override("a.b=[1, 2]") == (["a", "b"], [1, 2])
    assert parse_override("audio.options={freeze: all}") == (["audio", "options"], {"freeze": "all"})
    doc = apply_overrides({"x": {"y": 1}}, ["x.z=2", "new.key=text"])
    assert doc == {"x": {"y": 1, "z": 2}, "new": {"key": "text"}}


def test_bad_overrides_name_the_field():
    with pytest.raises(ConfigError, match="gru_dim"):
        load_pipeline("beat-demo", ["model.gru_dim=zero"])
    with pytest.raises(ConfigError, match="noise_encoder"):
        load_pipeline("beat-demo", ["model.noise_encoder=transformer"])
    with pytest.raises(ConfigError, match="bogus"):
        load_pipeline("beat-demo", ["train.bogus=1"])
    with pytest.raises(ConfigError, match="expected section.key=value"):
        load_pipeline("beat-demo", ["train.epochs"])
    with pytest.raises(ConfigError, match="epochs"):
        load_pipeline("beat-demo", ["train.epochs=0"])


def test_bad_files(tmp_path):
    with pytest.raises(SourceNotFoundError, match="bundled pipelines"):
        load_pipeline("no-such-pipeline")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nsplit: {scheme: random}\nmodel: {gru_dim: -1}\n")
    with pytest.raises(ConfigError, match="gru_dim"):
        load_pipeline(bad)
    unsafe = tmp_path / "unsafe.yaml"
    unsafe.write_text("name: !!python/object/apply:os.system ['echo hi']\nsplit: {scheme: random}\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_pipeline(unsafe)  # yaml.safe_load refuses to construct Python objects
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_pipeline(broken)


def test_round_trip_through_a_checkpoint_dict():
    pipe = load_pipeline("biwi-demo", ["train.epochs=2"])
    again = pipeline_from_dict(pipe.to_dict())
    assert again.to_dict() == pipe.to_dict()
