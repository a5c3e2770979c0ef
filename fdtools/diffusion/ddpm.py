"""Ancestral DDPM sampling with optional respacing, following the diffusers scheduler contract.

``DDPMScheduler`` is a plain object (not an ``nn.Module``) whose constructor arguments form a JSON-able
config (``config`` / ``from_config``), so a checkpoint can carry it and a DDIM scheduler can be built
from the same config. The contract:

* ``add_noise(original, noise, timesteps)`` -> x_t = sqrt(abar_t) x0 + sqrt(1 - abar_t) noise
* ``set_timesteps(n)`` keeps ``n`` evenly spaced steps of the training chain (``n`` = all by default);
  respaced steps use the betas implied by the kept alpha_bar values (improved-diffusion ``SpacedDiffusion``),
  and ``timesteps`` always holds *original* training indices, so the model sees valid t values.
* ``step(model_output, t, sample, generator)`` -> ``SchedulerOutput(prev_sample, pred_original_sample)``

``prediction_type`` is ``"sample"`` (the model predicts x0, as FaceDiffuser does), ``"epsilon"`` or
``"v_prediction"``. The variance is the posterior variance ("fixed_small", the reference) or beta_t
("fixed_large"). Timestep indices run 0 .. T-1; index 0 is the least noisy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from fdtools.diffusion.schedules import BETA_SCHEDULES, make_betas

PREDICTION_TYPES = ("sample", "epsilon", "v_prediction")
VARIANCE_TYPES = ("fixed_small", "fixed_large")


@dataclass
class SchedulerOutput:
    """Result of one reverse step: x_{t-1} and the current estimate of x0."""

    prev_sample: torch.Tensor
    pred_original_sample: torch.Tensor


def _extract(values: torch.Tensor, timesteps: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    """values[timesteps] reshaped to broadcast against ``like`` (batch first)."""
    out = values.to(like.device)[timesteps.to(like.device).long()].to(like.dtype)
    return out.reshape(out.shape + (1,) * (like.ndim - out.ndim))


class DDPMScheduler:
    """Discrete Gaussian diffusion with ancestral sampling (Ho et al. 2020)."""

    def __init__(
        self,
        num_train_timesteps: int = 1000,
        beta_schedule: str = "cosine",
        prediction_type: str = "sample",
        variance_type: str = "fixed_small",
        beta_start: float | None = None,
        beta_end: float | None = None,
        clip_sample: float | None = None,
    ) -> None:
        if beta_schedule not in BETA_SCHEDULES:
            raise ValueError(f"unknown beta_schedule {beta_schedule!r}; known: {', '.join(BETA_SCHEDULES)}")
        if prediction_type not in PREDICTION_TYPES:
            raise ValueError(f"unknown prediction_type {prediction_type!r}; known: {', '.join(PREDICTION_TYPES)}")
        if variance_type not in VARIANCE_TYPES:
            raise ValueError(f"unknown variance_type {variance_type!r}; known: {', '.join(VARIANCE_TYPES)}")
        self.num_train_timesteps = int(num_train_timesteps)
        self.beta_schedule = beta_schedule
        self.prediction_type = prediction_type
        self.variance_type = variance_type
        self.beta_start = beta_start
        self.beta_end = beta_end
        self.clip_sample = clip_sample
        betas = make_betas(beta_schedule, self.num_train_timesteps, beta_start=beta_start, beta_end=beta_end)
        self.betas = torch.from_numpy(betas)
        self.alphas_cumprod = torch.from_numpy(np.cumprod(1.0 - betas))
        self.set_timesteps(self.num_train_timesteps)

    # -- configuration -------------------------------------------------------------------------
    @property
    def config(self) -> dict[str, Any]:
        """Constructor arguments as a JSON-able dict."""
        return {
            "num_train_timesteps": self.num_train_timesteps,
            "beta_schedule": self.beta_schedule,
            "prediction_type": self.prediction_type,
            "variance_type": self.variance_type,
            "beta_start": self.beta_start,
            "beta_end": self.beta_end,
            "clip_sample": self.clip_sample,
        }

    @classmethod
    def from_config(cls, config: dict[str, Any], **overrides: Any) -> "DDPMScheduler":
        """Build a scheduler from a ``config`` dict (unknown keys such as ``eta`` are ignored)."""
        keys = ("num_train_timesteps", "beta_schedule", "prediction_type", "variance_type", "beta_start", "beta_end", "clip_sample")
        kwargs = {k: config[k] for k in keys if k in config}
        kwargs.update(overrides)
        return cls(**kwargs)

    # -- forward process -----------------------------------------------------------------------
    def add_noise(self, original_samples: torch.Tensor, noise: torch.Tensor, timesteps: torch.Tensor) -> torch.Tensor:
        """x_t for a batch of clean samples and per-item training timesteps (B,)."""
        abar = _extract(self.alphas_cumprod, timesteps, original_samples)
        return abar.sqrt() * original_samples + (1.0 - abar).sqrt() * noise

    def get_velocity(self, sample: torch.Tensor, noise: torch.Tensor, timesteps: torch.Tensor) -> torch.Tensor:
        """The v-prediction target sqrt(abar) noise - sqrt(1 - abar) x0."""
        abar = _extract(self.alphas_cumprod, timesteps, sample)
        return abar.sqrt() * noise - (1.0 - abar).sqrt() * sample

    # -- reverse process -----------------------------------------------------------------------
    def set_timesteps(self, num_inference_steps: int | None = None, device: str | torch.device | None = None) -> None:
        """Keep ``num_inference_steps`` evenly spaced training steps (all of them when None)."""
        n = self.num_train_timesteps if num_inference_steps is None else int(num_inference_steps)
        if not 1 <= n <= self.num_train_timesteps:
            raise ValueError(f"num_inference_steps must be in 1..{self.num_train_timesteps}, got {n}")
        self.num_inference_steps = n
        kept = np.unique(np.round(np.linspace(0, self.num_train_timesteps - 1, n)).astype(np.int64))
        self.timesteps = torch.from_numpy(kept[::-1].copy()).to(device or "cpu")
        # previous kept step of each kept step (-1 = x0)
        self._prev = {int(t): (int(kept[i - 1]) if i > 0 else -1) for i, t in enumerate(kept)}

    def previous_timestep(self, timestep: int) -> int:
        """The kept training index that follows ``timestep`` in the reverse chain (-1 after the last)."""
        return self._prev[int(timestep)]

    def _alpha_bar(self, t: int) -> torch.Tensor:
        return self.alphas_cumprod[t] if t >= 0 else torch.tensor(1.0, dtype=torch.float64)

    def predict_original(self, model_output: torch.Tensor, timestep: int, sample: torch.Tensor) -> torch.Tensor:
        """x0 implied by the model output under ``prediction_type``."""
        abar = self._alpha_bar(int(timestep)).to(sample.dtype)
        if self.prediction_type == "sample":
            x0 = model_output
        elif self.prediction_type == "epsilon":
            x0 = (sample - (1 - abar).sqrt() * model_output) / abar.sqrt()
        else:
            x0 = abar.sqrt() * sample - (1 - abar).sqrt() * model_output
        if self.clip_sample is not None:
            x0 = x0.clamp(-self.clip_sample, self.clip_sample)
        return x0

    def step(
        self,
        model_output: torch.Tensor,
        timestep: int | torch.Tensor,
        sample: torch.Tensor,
        generator: torch.Generator | None = None,
        noise: torch.Tensor | None = None,
    ) -> SchedulerOutput:
        """One ancestral step x_t -> x_{t_prev} from the posterior q(x_{t_prev} | x_t, x0_hat).

        ``noise``: the standard normal draw to use (shape of ``sample``) instead of one from ``generator``.
        """
        t = int(timestep)
        t_prev = self.previous_timestep(t)
        abar_t, abar_prev = self._alpha_bar(t), self._alpha_bar(t_prev)
        beta_t = 1 - abar_t / abar_prev  # the effective beta of a (possibly respaced) step
        x0 = self.predict_original(model_output, t, sample)
        c0 = (abar_prev.sqrt() * beta_t / (1 - abar_t)).to(sample.dtype)
        ct = ((1 - beta_t).sqrt() * (1 - abar_prev) / (1 - abar_t)).to(sample.dtype)
        mean = c0 * x0 + ct * sample
        if t_prev < 0:
            return SchedulerOutput(prev_sample=mean, pred_original_sample=x0)
        if self.variance_type == "fixed_small":
            variance = beta_t * (1 - abar_prev) / (1 - abar_t)
        else:
            variance = beta_t
        noise = self._step_noise(sample, generator, noise)
        return SchedulerOutput(prev_sample=mean + variance.sqrt().to(sample.dtype) * noise, pred_original_sample=x0)

    @staticmethod
    def _step_noise(sample: torch.Tensor, generator: torch.Generator | None, noise: torch.Tensor | None) -> torch.Tensor:
        """The step's standard normal draw: ``noise`` when given, else one from ``generator`` (on its device)."""
        if noise is None:
            noise = torch.randn(sample.shape, generator=generator, device=generator.device if generator is not None else sample.device, dtype=sample.dtype)
        return noise.to(sample.device, sample.dtype)

    def needs_noise(self, timestep: int) -> bool:
        """Whether :meth:`step` at ``timestep`` draws noise."""
        return self.previous_timestep(int(timestep)) >= 0
