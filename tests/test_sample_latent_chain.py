"""The latent chain (sampling without a full-width product per step) equals the full-width chain,
and ``precision: auto`` picks from a cached measurement."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from fdtools.diffusion import DDPMScheduler
from fdtools.errors import ConfigError
from fdtools.model.config import ModelConfig
from fdtools.model.facediffuser import build_model
from fdtools.sample.engine import SamplerSettings, WindowDenoiser

N_TRAIN = 50


def _fake_run(noise_encoder: str, channels: int = 300, subjects: int = 2):
    """A small vertex model with non-zero output weights (zero-initialised ones would make any chain trivial)."""
    torch.manual_seed(0)
    cfg = ModelConfig(feature_dim=16, gru_dim=16, gru_layers=2, noise_encoder=noise_encoder, kind="vertex", n_channels=channels,
                      n_subjects=subjects, audio_frames_per_frame=2, diffusion_steps=N_TRAIN, output_init="normal",
                      timestep_embedding="onehot")
    model = build_model(cfg, "logmel", {"dim": 8}).eval()
    model.set_normalization(torch.randn(channels) * 0.1, torch.rand(channels) + 0.5)
    scheduler = DDPMScheduler(num_train_timesteps=N_TRAIN).config
    return SimpleNamespace(model=model, device=torch.device("cpu"), train_subjects=[f"S{i}" for i in range(subjects)],
                           checkpoint={"scheduler": scheduler})


def _denoise(run, sampler: str, steps: int, chain: str, n_frames: int = 40, eta: float = 0.0, window: int | None = None,
             into: bool = False, pieces: bool = False):
    rng = np.random.default_rng(1)
    templates = [rng.normal(size=run.model.config.n_channels).astype(np.float32) for _ in range(3)]
    settings = SamplerSettings(sampler=sampler, steps=steps, eta=eta, seed=5)
    denoiser = WindowDenoiser(run, ["S0", "S1", "S0"], templates, [5, 6, 7], settings, chain=chain)
    features = torch.from_numpy(rng.normal(size=(1, n_frames, run.model.audio_proj.in_features)).astype(np.float32))
    window = window or n_frames
    if into:  # every window written into its slice of one clip-long result
        out = np.full((3, n_frames, run.model.config.n_channels), np.nan, np.float32)
        for s in range(0, n_frames, window):
            part = out[:, s:s + window]
            assert denoiser.denoise(features[:, s:s + window], s, into=part) is part
        return out, denoiser
    if pieces:  # every window as the pieces a store is written from, checked to tile it in order
        parts, denoiser.piece_offsets = [], []
        for s in range(0, n_frames, window):
            offsets = []
            for offset, frames in denoiser.denoise_pieces(features[:, s:s + window], s):
                offsets.append(offset)
                parts.append(frames.copy())
            assert offsets[0] == 0 and offsets == sorted(offsets)
            denoiser.piece_offsets.append(offsets)
        return np.concatenate(parts, axis=1), denoiser
    parts = [denoiser.denoise(features[:, s:s + window], s) for s in range(0, n_frames, window)]
    return np.concatenate(parts, axis=1), denoiser


@pytest.mark.parametrize("noise_encoder", ["conv_pool", "mlp", "linear"])
@pytest.mark.parametrize("sampler,steps", [("ddim", 8), ("dpmpp", 6)])
def test_latent_chain_equals_full_chain(noise_encoder, sampler, steps):
    if sampler == "dpmpp":
        pytest.importorskip("diffusers")
    run = _fake_run(noise_encoder)
    full, _ = _denoise(run, sampler, steps, "full", window=16)
    latent, denoiser = _denoise(run, sampler, steps, "latent", window=16)  # windows: GRU states carried per step
    assert denoiser.uses_latent_chain(16)
    scale = float(np.abs(full).max())
    np.testing.assert_allclose(latent, full, rtol=0, atol=2e-5 * scale)


def test_auto_chain_choice_and_where_it_cannot_apply():
    run = _fake_run("conv_pool", channels=3000)
    _, denoiser = _denoise(run, "ddim", 20, "auto")
    assert denoiser.uses_latent_chain(100)  # wide output, many steps: fewer multiply-adds
    _, one_step = _denoise(run, "ddim", 1, "auto")
    assert not one_step.uses_latent_chain(16)  # one step: the product W_n W_o would cost more than it saves
    _, noisy = _denoise(run, "ddim", 4, "auto", eta=1.0)
    assert not noisy.uses_latent_chain(100)  # fresh noise every step is full width
    with pytest.raises(ConfigError):
        _denoise(run, "ddpm", 4, "latent")
    none_encoder = _fake_run("none", channels=12)
    _, raw = _denoise(none_encoder, "ddim", 20, "auto")
    assert not raw.uses_latent_chain(100)


def test_auto_precision_uses_the_cached_measurement(tmp_path, monkeypatch):
    from fdtools.sample import precision

    monkeypatch.setenv("FDTOOLS_CACHE_DIR", str(tmp_path))
    calls = []

    def fake_measure(device):
        calls.append(device)
        return {"fp32_s": 1.0, "bf16_s": 3.0, "choice": "fp32"}

    monkeypatch.setattr(precision, "measure", fake_measure)
    device = torch.device("cpu")
    assert precision.auto_precision(device) == "fp32"
    assert precision.auto_precision(device) == "fp32" and len(calls) == 1  # measured once, then read back
    cache = json.loads((tmp_path / "precision.json").read_text())
    key = precision.machine_key(device)
    cache[key]["choice"] = "bf16"
    (tmp_path / "precision.json").write_text(json.dumps(cache))
    assert precision.auto_precision(device) == "bf16" and len(calls) == 1


def test_measured_choice_prefers_fp32_unless_bf16_is_clearly_faster():
    from fdtools.sample import precision

    entry = precision.measure(torch.device("cpu"))
    assert entry["choice"] == ("bf16" if entry["bf16_s"] * precision.MIN_SPEEDUP <= entry["fp32_s"] else "fp32")


@pytest.mark.parametrize("chain,sampler", [("latent", "ddim"), ("full", "ddim"), ("full", "ddpm")])
def test_windows_written_into_the_clip_result_equal_returned_windows(chain, sampler):
    run = _fake_run("linear")
    returned, _ = _denoise(run, sampler, 4, chain, window=16)
    written, _ = _denoise(run, sampler, 4, chain, window=16, into=True)
    np.testing.assert_array_equal(written, returned)
    denoiser = WindowDenoiser(run, ["S0"], [np.zeros(run.model.config.n_channels, np.float32)], [0],
                              SamplerSettings(sampler="ddim", steps=2, eta=0.0, seed=0))
    features = torch.zeros(1, 16, run.model.audio_proj.in_features)
    with pytest.raises(ValueError, match="into must be float32"):
        denoiser.denoise(features, 0, into=np.zeros((1, 15, run.model.config.n_channels), np.float32))


@pytest.mark.parametrize("chain,sampler", [("latent", "ddim"), ("full", "ddim"), ("full", "ddpm")])
def test_windows_in_pieces_equal_whole_windows(chain, sampler):
    from fdtools.sample.engine import LATENT_NOISE_CHUNK

    run = _fake_run("linear")
    n_frames, window = 2 * LATENT_NOISE_CHUNK + 48, LATENT_NOISE_CHUNK + 32  # two windows of two pieces, the last pieces short
    whole, _ = _denoise(run, sampler, 3, chain, n_frames=n_frames, window=window)
    pieced, denoiser = _denoise(run, sampler, 3, chain, n_frames=n_frames, window=window, pieces=True)
    assert denoiser.uses_latent_chain(window) == (chain == "latent")
    # the latent chain's windows come in chunks of output frames, the full chain's whole
    expected = [[0, LATENT_NOISE_CHUNK]] * 2 if chain == "latent" else [[0]] * 2
    assert denoiser.piece_offsets == expected
    np.testing.assert_array_equal(pieced, whole)
