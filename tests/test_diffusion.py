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


# --- steps against hand-computed values and against diffusers' own schedulers, on one fixed schedule ---

FIXED_T = 50


def _alpha_bars(T: int) -> np.ndarray:
    """alpha_bar_t of the cosine schedule, written out here (s = 0.008, betas clipped at 0.999)."""
    f = [math.cos((t / T + 0.008) / 1.008 * math.pi / 2) ** 2 for t in range(T + 1)]
    return np.cumprod([1 - min(1 - f[i + 1] / f[i], 0.999) for i in range(T)])


def test_respaced_ddim_visits_the_expected_indices_and_steps_to_the_previous_one():
    sched = DDIMScheduler(num_train_timesteps=FIXED_T, eta=0.0)
    sched.set_timesteps(10)
    # round(linspace(0, 49, 10)) = 0 5 11 16 22 27 33 38 44 49, walked downwards
    assert sched.timesteps.tolist() == [49, 44, 38, 33, 27, 22, 16, 11, 5, 0]
    abar = _alpha_bars(FIXED_T)
    g = torch.Generator().manual_seed(0)
    x_t, x0 = torch.randn(1, 4, 3, generator=g, dtype=torch.float64), torch.randn(1, 4, 3, generator=g, dtype=torch.float64)
    for t, t_prev in [(49, 44), (27, 22), (11, 5), (5, 0)]:
        eps = (x_t - math.sqrt(abar[t]) * x0) / math.sqrt(1 - abar[t])
        expected = math.sqrt(abar[t_prev]) * x0 + math.sqrt(1 - abar[t_prev]) * eps
        torch.testing.assert_close(sched.step(x0, t, x_t).prev_sample, expected, rtol=0, atol=1e-12)
    # the last step lands on the predicted x0
    torch.testing.assert_close(sched.step(x0, 0, x_t).prev_sample, x0, rtol=0, atol=0)


def test_respaced_ddpm_step_is_the_posterior_between_kept_indices():
    sched = DDPMScheduler(num_train_timesteps=FIXED_T)
    sched.set_timesteps(10)
    abar = _alpha_bars(FIXED_T)
    g = torch.Generator().manual_seed(1)
    x_t, x0, z = (torch.randn(1, 4, 3, generator=g, dtype=torch.float64) for _ in range(3))
    for t, t_prev in [(44, 38), (16, 11)]:
        beta = 1 - abar[t] / abar[t_prev]  # the respaced chain's beta (improved-diffusion SpacedDiffusion)
        mean = (math.sqrt(abar[t_prev]) * beta / (1 - abar[t])) * x0 + (math.sqrt(1 - beta) * (1 - abar[t_prev]) / (1 - abar[t])) * x_t
        std = math.sqrt(beta * (1 - abar[t_prev]) / (1 - abar[t]))
        torch.testing.assert_close(sched.step(x0, t, x_t, noise=z).prev_sample, mean + std * z, rtol=0, atol=1e-12)


def _diffusers_config() -> dict:
    return dict(num_train_timesteps=FIXED_T, trained_betas=DDPMScheduler(num_train_timesteps=FIXED_T).betas.numpy(),
                prediction_type="sample", clip_sample=False)


def _in_float64(scheduler):
    """diffusers keeps trained betas in float32; the same schedule in float64, so only the step formulas are compared."""
    scheduler.betas = torch.from_numpy(cosine_betas(FIXED_T))
    scheduler.alphas = 1.0 - scheduler.betas
    scheduler.alphas_cumprod = torch.cumprod(scheduler.alphas, dim=0)
    scheduler.final_alpha_cumprod = torch.tensor(1.0, dtype=torch.float64)
    scheduler.one = torch.tensor(1.0, dtype=torch.float64)
    return scheduler


@pytest.mark.parametrize("t", [49, 30, 7, 1, 0])
def test_ddim_step_equals_diffusers_ddim(t):
    diffusers = pytest.importorskip("diffusers")
    theirs = _in_float64(diffusers.DDIMScheduler(**_diffusers_config(), set_alpha_to_one=True, steps_offset=0, timestep_spacing="leading"))
    theirs.set_timesteps(FIXED_T)
    ours = DDIMScheduler(num_train_timesteps=FIXED_T, eta=0.0)
    g = torch.Generator().manual_seed(t)
    x_t, x0 = torch.randn(1, 5, 3, generator=g, dtype=torch.float64), torch.randn(1, 5, 3, generator=g, dtype=torch.float64)
    expected = theirs.step(x0, t, x_t, eta=0.0).prev_sample
    torch.testing.assert_close(ours.step(x0, t, x_t).prev_sample, expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("t", [49, 30, 7, 1, 0])
def test_ddpm_step_equals_diffusers_ddpm(t):
    diffusers = pytest.importorskip("diffusers")
    theirs = _in_float64(diffusers.DDPMScheduler(**_diffusers_config(), variance_type="fixed_small"))
    theirs.set_timesteps(FIXED_T)
    ours = DDPMScheduler(num_train_timesteps=FIXED_T)
    g = torch.Generator().manual_seed(100 + t)
    x_t, x0 = torch.randn(1, 5, 3, generator=g, dtype=torch.float64), torch.randn(1, 5, 3, generator=g, dtype=torch.float64)
    expected = theirs.step(x0, t, x_t, generator=torch.Generator().manual_seed(7)).prev_sample
    z = torch.randn(x_t.shape, generator=torch.Generator().manual_seed(7), dtype=torch.float64)  # diffusers' draw
    torch.testing.assert_close(ours.step(x0, t, x_t, noise=z).prev_sample, expected, rtol=0, atol=1e-12)
