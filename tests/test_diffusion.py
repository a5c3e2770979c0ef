"""Beta schedules and the DDPM / DDIM schedulers (diffusers-like contract)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from fdtools.diffusion import DDIMScheduler, DDPMScheduler, cosine_betas, linear_betas, make_scheduler


def test_cosine_betas_match_the_closed_form():
    betas = cosine_betas(10)
    f = lambda t: math.cos((t / 10 + 0.008) / 1.008 * math.pi / 2) ** 2  # noqa: E731
    expected = [min(1 - f(i + 1) / f(i), 0.999) for i in range(10)]
    np.testing.assert_allclose(betas, expected, rtol=1e-12)
    assert betas[-1] == pytest.approx(0.999)
    assert np.all(np.diff(betas) > 0)


def test_linear_betas_scale_with_the_step_count():
    np.testing.assert_allclose(linear_betas(1000)[[0, -1]], [1e-4, 0.02])
    np.testing.assert_allclose(linear_betas(500)[[0, -1]], [2e-4, 0.04])
    with pytest.raises(ValueError):
        linear_betas(10, beta_start=0.5, beta_end=0.1)


def test_add_noise_matches_the_forward_process():
    sched = DDPMScheduler(num_train_timesteps=50, beta_schedule="linear")
    x0, noise = torch.randn(3, 4, 5), torch.randn(3, 4, 5)
    t = torch.tensor([0, 10, 49])
    out = sched.add_noise(x0, noise, t)
    abar = torch.cumprod(1 - torch.from_numpy(linear_betas(50)), 0)[t].float().view(3, 1, 1)
    torch.testing.assert_close(out, abar.sqrt() * x0 + (1 - abar).sqrt() * noise)


def test_perfect_x0_prediction_recovers_the_sample_with_ddpm_and_ddim():
    x0 = torch.randn(2, 6, 3, dtype=torch.float64)
    for sched in (DDPMScheduler(num_train_timesteps=100), DDIMScheduler(num_train_timesteps=100)):
        sched.set_timesteps(10)
        x = torch.randn(x0.shape, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
        for t in sched.timesteps.tolist():
            x = sched.step(x0, t, x, generator=torch.Generator().manual_seed(t)).prev_sample
        torch.testing.assert_close(x, x0, atol=1e-6, rtol=0)


def test_respaced_timesteps_are_original_indices_and_end_at_zero():
    sched = DDPMScheduler(num_train_timesteps=1000)
    sched.set_timesteps(4)
    assert sched.timesteps.tolist() == [999, 666, 333, 0]
    assert sched.previous_timestep(666) == 333 and sched.previous_timestep(0) == -1
    with pytest.raises(ValueError):
        sched.set_timesteps(0)


def test_ddpm_posterior_step_has_the_reference_mean_and_variance():
    sched = DDPMScheduler(num_train_timesteps=20)
    x_t, x0 = torch.randn(1, 2, 3, dtype=torch.float64), torch.randn(1, 2, 3, dtype=torch.float64)
    t = 10
    betas = torch.from_numpy(cosine_betas(20))
    abar = torch.cumprod(1 - betas, 0)
    c1 = betas[t] * abar[t - 1].sqrt() / (1 - abar[t])
    c2 = (1 - abar[t - 1]) * (1 - betas[t]).sqrt() / (1 - abar[t])
    var = betas[t] * (1 - abar[t - 1]) / (1 - abar[t])
    gen = torch.Generator().manual_seed(5)
    out = sched.step(x0, t, x_t, generator=gen)
    z = torch.randn(x_t.shape, generator=torch.Generator().manual_seed(5), dtype=torch.float64)
    torch.testing.assert_close(out.prev_sample, c1 * x0 + c2 * x_t + var.sqrt() * z)
    torch.testing.assert_close(out.pred_original_sample, x0)


def test_epsilon_prediction_is_converted_to_x0():
    sched = DDPMScheduler(num_train_timesteps=30, prediction_type="epsilon")
    x0, eps = torch.randn(1, 4, 2, dtype=torch.float64), torch.randn(1, 4, 2, dtype=torch.float64)
    x_t = sched.add_noise(x0, eps, torch.tensor([12]))
    torch.testing.assert_close(sched.predict_original(eps, 12, x_t), x0)


def test_config_round_trip_and_ddim_from_a_ddpm_config():
    ddpm = DDPMScheduler(num_train_timesteps=77, beta_schedule="linear", variance_type="fixed_large")
    again = DDPMScheduler.from_config(ddpm.config)
    torch.testing.assert_close(again.alphas_cumprod, ddpm.alphas_cumprod)
    ddim = make_scheduler("ddim", ddpm.config, eta=0.5)
    assert isinstance(ddim, DDIMScheduler) and ddim.eta == 0.5 and ddim.num_train_timesteps == 77
    with pytest.raises(ValueError):
        make_scheduler("euler", ddpm.config)
    with pytest.raises(ValueError):
        DDPMScheduler(prediction_type="noise")
