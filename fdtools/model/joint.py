"""JointFaceDiffuser: one audio path and GRU trunk, one input and output head per dataset.

Every head is a full :class:`~fdtools.model.facediffuser.FaceDiffuser` whose trunk modules (audio
encoder and projection, timestep embedding, fusion norm, GRU, style embedding) are *the same module
objects* in every head; only the noise encoder (x_t -> L), the output layer (GRU -> C) and the
normalisation buffers are the head's own. So a head is an ordinary single-dataset model: sampling,
streaming and evaluation use it unchanged, and its state dict has the single-dataset keys.

The style embedding covers the union of (dataset, subject): head ``d`` sees it through
:class:`HeadStyle`, which maps the head's own subject indices to union rows, so a head keeps the
subject list of its dataset.

A mixed batch (items of several datasets) runs the trunk once: each item group passes its head's
noise encoder, the fused sequence goes through the one GRU, and each group takes its head's output.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torch import nn

from fdtools.audio.encoders import AudioEncoder
from fdtools.errors import ConfigError
from fdtools.model.config import ModelConfig
from fdtools.model.facediffuser import FaceDiffuser
from fdtools.model.layers import StyleEmbedding

# the modules every head shares (attribute names of FaceDiffuser)
TRUNK_MODULES = ("audio_encoder", "audio_proj", "time_embed", "fusion_norm", "gru")
# trunk options that must agree between heads
TRUNK_OPTIONS = ("feature_dim", "audio_path", "gru_dim", "gru_layers", "dropout", "timestep_embedding", "fusion_norm",
                 "audio_dim", "audio_frames_per_frame", "diffusion_steps")


class HeadStyle(nn.Module):
    """The shared union style embedding, indexed by one head's own subject numbers."""

    def __init__(self, shared: StyleEmbedding, union_index: list[int]) -> None:
        super().__init__()
        self.shared = shared
        self.register_buffer("union_index", torch.as_tensor(union_index, dtype=torch.long), persistent=False)

    def forward(self, hidden: torch.Tensor, subject: torch.Tensor) -> torch.Tensor:
        local = subject.long().clamp(0, len(self.union_index) - 1)
        return self.shared(hidden, self.union_index.to(local.device)[local])


class JointFaceDiffuser(nn.Module):
    """Heads (name -> FaceDiffuser) sharing one trunk; ``subjects[name]``: each head's training subjects."""

    def __init__(self, configs: Mapping[str, ModelConfig], encoder: AudioEncoder, subjects: Mapping[str, list[str]],
                 style: bool = True) -> None:
        super().__init__()
        if not configs:
            raise ConfigError("a joint model needs at least one head")
        names = list(configs)
        first = configs[names[0]]
        for name in names[1:]:
            differ = [o for o in TRUNK_OPTIONS if getattr(configs[name], o) != getattr(first, o)]
            if differ:
                raise ConfigError(f"heads {names[0]} and {name} cannot share a trunk: they differ in {', '.join(differ)}"
                                  + (" (k: audio frames per motion frame; train the heads at frame rates with the same k)"
                                     if "audio_frames_per_frame" in differ else ""))
        for name, cfg in configs.items():
            if cfg.resolved_noise_encoder == "none":
                raise ConfigError(f"head {name}: model.noise_encoder none feeds raw x_t ({cfg.n_channels} wide) to the GRU; "
                                  "a shared trunk needs an x_t projection (linear, mlp or conv_pool)")
        self.head_names = names
        self.subjects = {name: list(subjects[name]) for name in names}
        self.union_subjects = [(name, s) for name in names for s in self.subjects[name]]
        heads = {}
        for name in names:
            cfg = configs[name]
            heads[name] = FaceDiffuser(cfg, encoder)
        trunk = heads[names[0]]
        self.style = StyleEmbedding(len(self.union_subjects), first.gru_dim) if style and self.union_subjects else None
        offset = 0
        for name in names:
            head = heads[name]
            for attr in TRUNK_MODULES:
                setattr(head, attr, getattr(trunk, attr))
            n = len(self.subjects[name])
            head.style = HeadStyle(self.style, list(range(offset, offset + n))) if self.style is not None and head.config.uses_style else None
            offset += n
        self.heads = nn.ModuleDict(heads)

    @property
    def trunk(self) -> FaceDiffuser:
        return self.heads[self.head_names[0]]

    @property
    def audio_encoder(self) -> AudioEncoder:
        return self.trunk.audio_encoder

    def head(self, name: str) -> FaceDiffuser:
        if name not in self.heads:
            raise ConfigError(f"no head {name!r} in this joint model (heads: {', '.join(self.head_names)})")
        return self.heads[name]

    def union_index(self, name: str, local: torch.Tensor) -> torch.Tensor:
        """Union style rows of head ``name``'s subject indices."""
        offset = sum(len(self.subjects[n]) for n in self.head_names[: self.head_names.index(name)])
        return local.long() + offset

    def forward_mixed(self, groups: list[tuple[str, torch.Tensor, torch.Tensor, torch.Tensor | None]], timesteps: torch.Tensor,
                      audio_features: torch.Tensor, union_subject: torch.Tensor | None) -> dict[str, torch.Tensor]:
        """x0 predictions per head for one mixed batch.

        Args:
            groups: per head present ``(name, item indices (b,), x_t (b, T, C_name), model-space template (b, C) or None)``;
                item indices partition ``range(B)``.
            timesteps: ``(B,)``; audio_features: ``(B, T, k*Da)``; union_subject: ``(B,)`` union style rows.
        """
        trunk = self.trunk
        b, t = audio_features.shape[0], max(g[2].shape[1] for g in groups)
        order = torch.cat([g[1] for g in groups])
        noise = torch.cat([self.heads[name].noise_encoder(x_t) for name, _, x_t, _ in groups])
        noise = noise[torch.argsort(order)]  # back to batch order
        audio = trunk.audio_proj(audio_features[:, :t])
        time = trunk.time_embed(timesteps).unsqueeze(1).expand(b, t, -1)
        hidden, _ = trunk.gru(trunk.fusion_norm(torch.cat([audio, noise, time], dim=-1)))
        if self.style is not None:
            hidden = self.style(hidden, union_subject)
        out = {}
        for name, idx, _, template in groups:
            pred = self.heads[name].output(hidden[idx.to(hidden.device)])
            out[name] = pred + template.to(pred.dtype)[:, None] if template is not None else pred
        return out

    # -- checkpoints -----------------------------------------------------------------------------
    def checkpoint_state(self) -> dict[str, torch.Tensor]:
        """Every head's single-dataset state, prefixed ``name.``; shared tensors are saved once by torch.save."""
        return {f"{name}.{k}": v for name in self.head_names for k, v in self.heads[name].checkpoint_state().items()}

    def load_checkpoint_state(self, state: dict[str, torch.Tensor]) -> None:
        for name in self.head_names:
            prefix = f"{name}."
            self.heads[name].load_checkpoint_state({k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)})
        known = {f"{n}." for n in self.head_names}
        stray = [k for k in state if not any(k.startswith(p) for p in known)]
        if stray:
            raise ValueError(f"checkpoint holds heads this model lacks: {sorted({k.split('.')[0] for k in stray})}")
