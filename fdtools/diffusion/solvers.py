"""Higher-order ODE solvers from diffusers on a FaceDiffuser run's own schedule (no retraining).

``dpmpp``: DPM-Solver++ (2M, multistep; Lu et al. 2022) as implemented by diffusers'
``DPMSolverMultistepScheduler``, given the run's exact betas (``trained_betas``) and x0 prediction
(``prediction_type="sample"``). It follows the ``DDPMScheduler`` contract used by the sampler
(``set_timesteps`` / ``timesteps`` of original training indices / ``step``), but keeps a history of
model outputs, so one instance serves one chain (the sampler makes one per window).
Needs the ``diffusers`` package (``pip install 'fdtools[solvers]'``).
"""

from __future__ import annotations

from typing import Any

import torch

from fdtools.diffusion.ddpm import SchedulerOutput
from fdtools.diffusion.schedules import make_betas
from fdtools.errors import ConfigError

DEFAULT_STEPS = 20


class DPMSolverPlusPlus:
    """DPM-Solver++(2M) over ``num_inference_steps`` steps of a DDPM-trained chain."""

    stateful = True

    def __init__(self, num_train_timesteps: int = 1000, beta_schedule: str = "cosine", prediction_type: str = "sample",
                 beta_start: float | None = None, beta_end: float | None = None, solver_order: int = 2, **_: Any) -> None:
        try:
            from diffusers import DPMSolverMultistepScheduler
        except ImportError as err:
            raise ConfigError("the dpmpp sampler needs diffusers: pip install 'fdtools[solvers]'") from err
        if prediction_type not in ("sample", "epsilon", "v_prediction"):
            raise ConfigError(f"dpmpp: unsupported prediction_type {prediction_type!r}")
        self.num_train_timesteps = int(num_train_timesteps)
        betas = make_betas(beta_schedule, self.num_train_timesteps, beta_start=beta_start, beta_end=beta_end)
        self._inner = DPMSolverMultistepScheduler(
            num_train_timesteps=self.num_train_timesteps, trained_betas=betas.tolist(), prediction_type=prediction_type,
            algorithm_type="dpmsolver++", solver_order=solver_order, lower_order_final=True)
        self.set_timesteps(None)

    @classmethod
    def from_config(cls, config: dict[str, Any], **overrides: Any) -> "DPMSolverPlusPlus":
        return cls(**{**config, **overrides})

    def set_timesteps(self, num_inference_steps: int | None = None, device: str | torch.device | None = None) -> None:
        n = DEFAULT_STEPS if num_inference_steps is None else int(num_inference_steps)
        if not 1 <= n <= self.num_train_timesteps:
            raise ValueError(f"num_inference_steps must be in 1..{self.num_train_timesteps}, got {n}")
        self.num_inference_steps = n
        self._inner.set_timesteps(n)
        self.timesteps = self._inner.timesteps.to(torch.long)

    def step(self, model_output: torch.Tensor, timestep: int | torch.Tensor, sample: torch.Tensor,
             generator: torch.Generator | None = None, noise: torch.Tensor | None = None) -> SchedulerOutput:
        out = self._inner.step(model_output, int(timestep), sample)
        return SchedulerOutput(prev_sample=out.prev_sample.to(sample.dtype), pred_original_sample=model_output)

    def needs_noise(self, timestep: int) -> bool:
        return False
