"""The FaceDiffuser denoiser: shapes, switches, reference behaviours and normalisation."""

from __future__ import annotations

import pytest
import torch

from fdtools.audio.encoders import get_encoder
from fdtools.errors import ConfigError
from fdtools.model.config import ModelConfig
from fdtools.model.facediffuser import FaceDiffuser
from fdtools.model.layers import ConvPoolNoiseEncoder, OneHotTimestepEmbedding, sinusoidal_embedding


def make(kind: str = "vertex", **overrides) -> FaceDiffuser:
    torch.manual_seed(0)
    cfg = ModelConfig(feature_dim=16, gru_dim=24, gru_layers=2, dropout=0.0, kind=kind, n_channels=12 if kind == "vertex" else 7,
                      n_subjects=3, audio_dim=8, audio_frames_per_frame=2, diffusion_steps=50, **overrides)
    return FaceDiffuser(cfg, get_encoder("logmel", dim=8))


def test_vertex_model_starts_at_the_template_and_predicts_batched_x0():
    model = make("vertex")
    b, t = 3, 5
    x_t, audio = torch.randn(b, t, 12), torch.randn(b, t, 16)
    template = torch.randn(b, 12)
    out = model(x_t, torch.tensor([0, 10, 49]), audio, torch.tensor([0, 1, 2]), template)
    assert out.shape == (b, t, 12)
    # the output layer is zero-initialised, so x0_hat == template before training (reference)
    torch.testing.assert_close(out, template[:, None].expand(b, t, 12))
    assert model.config.resolved_noise_encoder == "conv_pool" and model.style is not None
    with pytest.raises(ValueError, match="subject"):
        model(x_t, torch.tensor([0, 1, 2]), audio, None, template)


def test_rig_model_is_b_facediffuser_by_default():
    model = make("rig", output_init="default")
    assert model.config.resolved_noise_encoder == "none" and model.style is None
    assert model.config.resolved_target == "absolute"
    assert model.gru.input_size == 2 * 16 + 7  # [audio L, raw x_t C, time L]
    out = model(torch.randn(2, 4, 7), torch.tensor([3, 4]), torch.randn(2, 4, 16))
    assert out.shape == (2, 4, 7) and out.abs().sum() > 0


def test_conv_pool_noise_encoder_acts_along_features_like_the_reference():
    enc = ConvPoolNoiseEncoder(n_channels=6, dim=4, kernel_size=3)
    x = torch.randn(2, 5, 6)
    out = enc(x)
    assert out.shape == (2, 5, 4)
    # frames are independent: time is treated as the batch
    torch.testing.assert_close(enc(x[:, 2:3]), out[:, 2:3])


def test_timestep_embeddings():
    emb = sinusoidal_embedding(torch.tensor([0.0, 1.5]), 6)
    assert emb.shape == (2, 6) and torch.allclose(emb[0, :3], torch.ones(3))
    onehot = OneHotTimestepEmbedding(10, 4)
    x = torch.tensor([2, 7])
    manual = torch.nn.functional.mish(torch.nn.functional.one_hot(x, 10).float() @ onehot.linear.weight.t() + onehot.linear.bias)
    torch.testing.assert_close(onehot(x), manual)
    model = make("vertex", timestep_embedding="onehot")
    assert isinstance(model.time_embed, OneHotTimestepEmbedding)


def test_causal_decoder_ignores_padding_after_a_sequence():
    model = make("rig", output_init="default")
    model.eval()
    x, a = torch.randn(1, 6, 7), torch.randn(1, 6, 16)
    full = model(x, torch.tensor([5]), a)
    padded = model(torch.cat([x, torch.zeros(1, 3, 7)], 1), torch.tensor([5]), torch.cat([a, torch.zeros(1, 3, 16)], 1))
    torch.testing.assert_close(padded[:, :6], full)


def test_normalisation_round_trip_for_displacement_targets():
    model = make("vertex")
    model.set_normalization(torch.linspace(-1, 1, 12), torch.linspace(0.5, 2, 12))
    frames, template = torch.randn(2, 4, 12), torch.randn(2, 12)
    y = model.to_model_space(frames, template)
    torch.testing.assert_close(model.to_data_space(y, template), frames)
    # the model-space template maps back to the data-space template
    mt = model.model_template(template, 2, torch.device("cpu"))
    torch.testing.assert_close(model.to_data_space(mt[:, None], template)[:, 0], template)


def test_encode_audio_gives_one_feature_vector_per_frame():
    model = make("rig")
    feats = model.encode_audio(torch.randn(2, 640 * 10 + 80), [10, 7], fps=25.0)
    assert feats.shape == (2, 10, 16)
    assert feats[1, 7:].abs().sum() == 0  # the shorter item is zero-padded


def test_config_validation():
    with pytest.raises(ConfigError, match="noise_encoder"):
        ModelConfig(noise_encoder="transformer")
    with pytest.raises(ConfigError, match="n_channels"):
        ModelConfig().validate()
    with pytest.raises(ConfigError, match="unknown model option"):
        ModelConfig.from_dict({"feature_dims": 3})
    cfg = ModelConfig(kind="vertex", n_subjects=1)
    assert not cfg.uses_style  # one training subject: nothing to condition on
