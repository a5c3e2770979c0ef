"""DDIM sampling (Song et al. 2021) on a DDPM-trained chain, with the same contract as ``DDPMScheduler``.

``eta = 0`` gives the deterministic DDIM sampler; ``eta = 1`` matches ancestral DDPM noise on the
respaced chain. Because a FaceDiffuser model predicts x0 and receives original training indices,
DDIM with few steps needs no retraining.
"""

from __future__ import annotations

from typing import Any

import torch

from fdtools.diffusion.ddpm import DDPMScheduler, SchedulerOutput


class DDIMScheduler(DDPMScheduler):
    """Deterministic (eta = 0) or stochastic DDIM steps over evenly spaced training indices."""

    def __init__(self, *args: Any, eta: float = 0.0, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if eta < 0:
            raise ValueError(f"eta must be >= 0, got {eta}")
        self.eta = float(eta)

    @property
    def config(self) -> dict[str, Any]:
        return {**super().config, "eta": self.eta}

    @classmethod
    def from_config(cls, config: dict[str, Any], **overrides: Any) -> "DDIMScheduler":
        eta = overrides.pop("eta", config.get("eta", 0.0))
        scheduler = super().from_config(config, **overrides)
        scheduler.eta = float(eta)
        return scheduler  # type: ignore[return-value]

    def step(
        self,
        model_output: torch.Tensor,
        timestep: int | torch.Tensor,
        sample: torch.Tensor,
        generator: torch.Generator | None = None,
        noise: torch.Tensor | None = None,
    ) -> SchedulerOutput:
        t = int(timestep)
        t_prev = self.previous_timestep(t)
        abar_t, abar_prev = self._alpha_bar(t), self._alpha_bar(t_prev)
        x0 = self.predict_original(model_output, t, sample)
        eps = (sample - abar_t.sqrt().to(sample.dtype) * x0) / (1 - abar_t).sqrt().to(sample.dtype)
        if t_prev < 0:
            return SchedulerOutput(prev_sample=x0, pred_original_sample=x0)
        sigma = self.eta * ((1 - abar_prev) / (1 - abar_t) * (1 - abar_t / abar_prev)).sqrt()
        direction = (1 - abar_prev - sigma**2).clamp(min=0).sqrt().to(sample.dtype) * eps
        prev = abar_prev.sqrt().to(sample.dtype) * x0 + direction
        if self.eta > 0:
            prev = prev + sigma.to(sample.dtype) * self._step_noise(sample, generator, noise)
        return SchedulerOutput(prev_sample=prev, pred_original_sample=x0)

    def needs_noise(self, timestep: int) -> bool:
        return self.eta > 0 and self.previous_timestep(int(timestep)) >= 0
