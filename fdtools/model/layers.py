"""Building blocks of the FaceDiffuser denoiser: timestep embeddings, noise encoders, style."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


def sinusoidal_embedding(timesteps: torch.Tensor, dim: int, max_period: float = 10000.0) -> torch.Tensor:
    """Transformer-style sin/cos features of (possibly fractional) timesteps ``(B,)`` -> ``(B, dim)``."""
    half = dim // 2
    freqs = torch.exp(-math.log(max_period) * torch.arange(half, dtype=torch.float32, device=timesteps.device) / half)
    args = timesteps.float()[:, None] * freqs[None]
    emb = torch.cat([torch.cos(args), torch.sin(args)], dim=-1)
    if dim % 2:
        emb = F.pad(emb, (0, 1))
    return emb


class SinusoidalTimestepEmbedding(nn.Module):
    """sin/cos(t) -> Linear -> SiLU -> Linear (MDM / FaceDiffDamm); valid for any t, so respacing works."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.dim = dim
        self.mlp = nn.Sequential(nn.Linear(dim, dim), nn.SiLU(), nn.Linear(dim, dim))

    def forward(self, timesteps: torch.Tensor) -> torch.Tensor:
        return self.mlp(sinusoidal_embedding(timesteps, self.dim))


class OneHotTimestepEmbedding(nn.Module):
    """one-hot(t over T steps) -> Linear(T, L) -> Mish: the reference FaceDiff / FaceDiffBeat embedding.

    Batched (the reference indexes a numpy identity matrix and only works for batch 1). As the model
    always receives original training indices, respaced sampling still feeds valid rows.
    """

    def __init__(self, num_steps: int, dim: int) -> None:
        super().__init__()
        self.num_steps = num_steps
        self.linear = nn.Linear(num_steps, dim)

    def forward(self, timesteps: torch.Tensor) -> torch.Tensor:
        index = timesteps.long().clamp(0, self.num_steps - 1)
        # one-hot @ W^T is a row lookup
        return F.mish(self.linear.weight.t()[index] + self.linear.bias)


class ConvPoolNoiseEncoder(nn.Module):
    """Reference V-FaceDiffuser noise encoder: Linear(C, 2L) -> Conv1d(1->1, k, 'same') -> ReLU -> MaxPool(2) -> ReLU.

    The convolution and the pooling act along the *feature* axis of each frame (the reference permutes
    x_t to (T, 1, 2L) and treats time as the batch), which is reproduced here.
    """

    def __init__(self, n_channels: int, dim: int, kernel_size: int = 9) -> None:
        super().__init__()
        self.linear = nn.Linear(n_channels, 2 * dim)
        self.conv = nn.Conv1d(1, 1, kernel_size, padding=kernel_size // 2)
        self.pool = nn.MaxPool1d(2, 2)

    @property
    def input_linear(self) -> nn.Linear:
        """The first (full-width) layer; :meth:`after_input_linear` does the rest."""
        return self.linear

    def after_input_linear(self, h: torch.Tensor) -> torch.Tensor:
        b, t, _ = h.shape
        h = F.relu(self.pool(F.relu(self.conv(h.reshape(b * t, 1, -1)))))
        return h.reshape(b, t, -1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.after_input_linear(self.linear(x))


class MLPNoiseEncoder(nn.Module):
    """Two fully connected layers (the paper's MLP ablation)."""

    def __init__(self, n_channels: int, dim: int) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(n_channels, 2 * dim), nn.ReLU(), nn.Linear(2 * dim, dim))

    @property
    def input_linear(self) -> nn.Linear:
        return self.net[0]

    def after_input_linear(self, h: torch.Tensor) -> torch.Tensor:
        return self.net[2](self.net[1](h))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


def noise_input_linear(encoder: nn.Module) -> nn.Linear | None:
    """The noise encoder's first layer when it is a Linear on x_t (conv_pool, mlp, linear), else None.

    Sampling uses it to run a deterministic chain in that layer's low-dimensional output space
    (:mod:`fdtools.sample.engine`), since a linear layer commutes with the samplers' linear steps.
    """
    if isinstance(encoder, nn.Linear):
        return encoder
    return getattr(encoder, "input_linear", None)


def noise_after_input_linear(encoder: nn.Module, h: torch.Tensor) -> torch.Tensor:
    """The rest of the noise encoder after :func:`noise_input_linear` (bias included in ``h``)."""
    return h if isinstance(encoder, nn.Linear) else encoder.after_input_linear(h)


def make_noise_encoder(kind: str, n_channels: int, dim: int, kernel_size: int = 9) -> tuple[nn.Module, int]:
    """The noise encoder named ``kind`` and its output width."""
    if kind == "conv_pool":
        return ConvPoolNoiseEncoder(n_channels, dim, kernel_size), dim
    if kind == "mlp":
        return MLPNoiseEncoder(n_channels, dim), dim
    if kind == "linear":
        return nn.Linear(n_channels, dim), dim
    if kind == "none":
        return nn.Identity(), n_channels
    raise ValueError(f"unknown noise encoder {kind!r}")


class StyleEmbedding(nn.Module):
    """Scale-only FiLM: GRU output * Linear(one-hot subject, no bias), as the reference."""

    def __init__(self, n_subjects: int, dim: int) -> None:
        super().__init__()
        self.n_subjects = n_subjects
        self.linear = nn.Linear(n_subjects, dim, bias=False)

    def forward(self, hidden: torch.Tensor, subject: torch.Tensor) -> torch.Tensor:
        one_hot = F.one_hot(subject.long().clamp(0, self.n_subjects - 1), self.n_subjects).to(hidden.dtype)
        return hidden * self.linear(one_hot).unsqueeze(1)
