"""Diffusion schedules and samplers (DDPM, DDIM) with a diffusers-like scheduler contract."""

from __future__ import annotations

from typing import Any

from fdtools.diffusion.ddim import DDIMScheduler
from fdtools.diffusion.ddpm import PREDICTION_TYPES, VARIANCE_TYPES, DDPMScheduler, SchedulerOutput
from fdtools.diffusion.schedules import BETA_SCHEDULES, cosine_betas, linear_betas, make_betas
from fdtools.diffusion.solvers import DPMSolverPlusPlus

SCHEDULERS = {"ddpm": DDPMScheduler, "ddim": DDIMScheduler, "dpmpp": DPMSolverPlusPlus}


def make_scheduler(name: str, config: dict[str, Any], **overrides: Any) -> DDPMScheduler:
    """Build the named scheduler (``ddpm``, ``ddim`` or ``dpmpp``) from a scheduler ``config`` dict."""
    if name not in SCHEDULERS:
        raise ValueError(f"unknown scheduler {name!r}; known: {', '.join(SCHEDULERS)}")
    return SCHEDULERS[name].from_config(config, **overrides)


__all__ = [
    "BETA_SCHEDULES",
    "PREDICTION_TYPES",
    "SCHEDULERS",
    "VARIANCE_TYPES",
    "DDIMScheduler",
    "DDPMScheduler",
    "DPMSolverPlusPlus",
    "SchedulerOutput",
    "cosine_betas",
    "linear_betas",
    "make_betas",
    "make_scheduler",
]
