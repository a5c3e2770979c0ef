"""Noise (beta) schedules for discrete-time Gaussian diffusion.

Two schedules are provided, both as float64 arrays of length ``num_steps``:

* ``cosine`` (Nichol & Dhariwal 2021), what the FaceDiffuser reference code actually uses:
  alpha_bar(t) = cos^2(((t / T) + s) / (1 + s) * pi / 2), beta_i = min(1 - alpha_bar((i+1)/T) / alpha_bar(i/T), 0.999).
* ``linear`` (Ho et al. 2020), what the FaceDiffuser paper's table states. Its end points are scaled by
  1000 / T as in guided-diffusion, so that any number of steps spans the same total noise.
"""

from __future__ import annotations

import math

import numpy as np

BETA_SCHEDULES = ("cosine", "linear")


def cosine_betas(num_steps: int, s: float = 0.008, max_beta: float = 0.999) -> np.ndarray:
    """Betas of the cosine schedule (guided-diffusion ``betas_for_alpha_bar``)."""
    if num_steps < 1:
        raise ValueError(f"num_steps must be >= 1, got {num_steps}")

    def alpha_bar(x: float) -> float:
        return math.cos((x + s) / (1 + s) * math.pi / 2) ** 2

    betas = [min(1 - alpha_bar((i + 1) / num_steps) / alpha_bar(i / num_steps), max_beta) for i in range(num_steps)]
    return np.asarray(betas, dtype=np.float64)


def linear_betas(num_steps: int, beta_start: float | None = None, beta_end: float | None = None) -> np.ndarray:
    """Betas rising linearly; defaults to 1e-4 .. 0.02 scaled by 1000 / num_steps."""
    if num_steps < 1:
        raise ValueError(f"num_steps must be >= 1, got {num_steps}")
    scale = 1000.0 / num_steps
    start = beta_start if beta_start is not None else scale * 1e-4
    end = beta_end if beta_end is not None else scale * 0.02
    if not 0 < start <= end < 1:
        raise ValueError(f"linear betas need 0 < beta_start <= beta_end < 1, got {start}, {end}")
    return np.linspace(start, end, num_steps, dtype=np.float64)


def make_betas(name: str, num_steps: int, **kwargs: float | None) -> np.ndarray:
    """Betas of the named schedule (``cosine`` or ``linear``)."""
    if name == "cosine":
        return cosine_betas(num_steps)
    if name == "linear":
        return linear_betas(num_steps, kwargs.get("beta_start"), kwargs.get("beta_end"))
    raise ValueError(f"unknown beta schedule {name!r}; known: {', '.join(BETA_SCHEDULES)}")
