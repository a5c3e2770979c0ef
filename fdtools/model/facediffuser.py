"""FaceDiffuser: a GRU denoiser that predicts clean animation x0 from audio, x_t and t.

One class serves both variants (see :class:`fdtools.model.config.ModelConfig`):

* **V-FaceDiffuser** (vertex data): noise encoder on x_t, subject style product, output added to the
  subject template.
* **B-FaceDiffuser** (rig / blendshape data): raw x_t, no template, no subject conditioning.

Data flow per frame (width L = feature_dim)::

    audio features (k encoder frames per motion frame) -> Linear(k*Da, L) --+   (audio_path="raw": as is)
    x_t -> noise encoder (-> L, or raw C)                                    +-> concat -> LayerNorm
    t -> timestep embedding (-> L)                                           --+        -> GRU (dropout)
    -> [* style(subject)] -> Linear(gru_dim, C) (zero-initialised) -> + template  = x0_hat

The model works in a *model space*: ``(frames - template) / std - mean`` style transforms recorded in
buffers (``target_mean``, ``target_std``), so a checkpoint alone maps predictions back to data space.
The audio encoder is a submodule, but it runs once per utterance (``encode_audio``), never per
denoising step: ``forward`` consumes the per-frame audio features it returns.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from fdtools.audio.align import align_features
from fdtools.audio.encoders import AudioEncoder
from fdtools.model.config import ModelConfig
from fdtools.model.layers import OneHotTimestepEmbedding, SinusoidalTimestepEmbedding, StyleEmbedding, make_noise_encoder


class FaceDiffuser(nn.Module):
    """x0-predicting denoiser for vertex (V-FaceDiffuser) and rig (B-FaceDiffuser) animation."""

    def __init__(self, config: ModelConfig, audio_encoder: AudioEncoder) -> None:
        super().__init__()
        config.validate()
        self.config = config
        c, dim = config.n_channels, config.feature_dim
        self.audio_encoder = audio_encoder
        audio_width = config.audio_frames_per_frame * config.audio_dim
        if config.audio_path == "raw":  # reference B-FaceDiffuser: raw features into the GRU
            self.audio_proj: nn.Module = nn.Identity()
        else:
            self.audio_proj = nn.Linear(audio_width, dim)
            audio_width = dim
        self.noise_encoder, noise_width = make_noise_encoder(config.resolved_noise_encoder, c, dim, config.noise_kernel_size)
        if config.timestep_embedding == "onehot":
            self.time_embed: nn.Module = OneHotTimestepEmbedding(config.diffusion_steps, dim)
        else:
            self.time_embed = SinusoidalTimestepEmbedding(dim)
        fused = audio_width + dim + noise_width
        self.fusion_norm = nn.LayerNorm(fused) if config.fusion_norm else nn.Identity()
        self.gru = nn.GRU(fused, config.gru_dim, num_layers=config.gru_layers, batch_first=True,
                          dropout=config.dropout if config.gru_layers > 1 else 0.0)
        self.style = StyleEmbedding(config.n_subjects, config.gru_dim) if config.uses_style else None
        self.output = nn.Linear(config.gru_dim, c)
        if config.output_init == "zero":
            nn.init.zeros_(self.output.weight)
            nn.init.zeros_(self.output.bias)
        elif config.output_init == "normal":
            nn.init.normal_(self.output.weight)
            nn.init.normal_(self.output.bias)
        self.register_buffer("target_mean", torch.zeros(c))
        self.register_buffer("target_std", torch.ones(c))

    # -- normalisation --------------------------------------------------------------------------
    def set_normalization(self, mean: torch.Tensor, std: torch.Tensor) -> None:
        """Record the per-channel statistics of the training target (displacement or absolute)."""
        self.target_mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        self.target_std.copy_(torch.as_tensor(std, dtype=torch.float32))

    def _offset(self, template: torch.Tensor | None, like: torch.Tensor) -> torch.Tensor:
        if template is not None and self.config.resolved_target == "displacement":
            return template.to(like.dtype)
        return torch.zeros(like.shape[0], like.shape[-1], dtype=like.dtype, device=like.device)

    def to_model_space(self, frames: torch.Tensor, template: torch.Tensor | None = None) -> torch.Tensor:
        """Data-space frames ``(B, T, C)`` -> the space the diffusion runs in."""
        return (frames - self._offset(template, frames)[:, None] - self.target_mean) / self.target_std

    def to_data_space(self, values: torch.Tensor, template: torch.Tensor | None = None) -> torch.Tensor:
        """Inverse of :meth:`to_model_space`."""
        return values * self.target_std + self.target_mean + self._offset(template, values)[:, None]

    def to_data_space_(self, values: torch.Tensor, template: torch.Tensor | None = None) -> torch.Tensor:
        """:meth:`to_data_space` in place (no full-width temporaries): ``values`` is overwritten and returned."""
        values.mul_(self.target_std).add_(self.target_mean)
        if template is not None and self.config.resolved_target == "displacement":
            values.add_(template.to(values.dtype)[:, None])
        return values

    def model_template(self, template: torch.Tensor | None, batch: int, device: torch.device) -> torch.Tensor:
        """The template in model space ``(B, C)``, added to the zero-initialised output.

        Without a template (rig data) it is the model-space origin, i.e. the training mean when
        standardising, zeros otherwise.
        """
        c = self.config.n_channels
        if template is None:
            return torch.zeros(batch, c, device=device)
        template = template.to(device).float()
        if self.config.resolved_target == "displacement":
            return ((-self.target_mean) / self.target_std).expand(batch, c)
        return (template - self.target_mean) / self.target_std

    # -- audio -----------------------------------------------------------------------------------
    def encode_frozen(self, frozen: torch.Tensor, n_frames: list[int] | None = None, fps: float | None = None,
                      feature_lengths: list[int] | None = None) -> torch.Tensor:
        """Cached front-end features (e.g. from the store) -> ``(B, T, k*Da)``.

        For an encoder whose head works frame by frame, ``frozen`` is already aligned, ``(B, T*k, Df)``.
        For a contextual head (a transformer, ``encoder.contextual_head``), ``frozen`` holds the 50 Hz
        front-end frames of each window, ``(B, A, Df)`` padded to the longest (``feature_lengths`` real
        frames each); the head runs on them and its output is aligned to ``n_frames`` motion frames at
        ``fps`` afterwards, exactly as :meth:`encode_audio` does on raw audio.
        """
        b, n, _ = frozen.shape
        k = self.config.audio_frames_per_frame
        if not self.audio_encoder.contextual_head:
            head = self.audio_encoder.forward_frozen(frozen)
            return head.reshape(b, n // k, k * head.shape[-1])
        if n_frames is None or fps is None:
            raise ValueError("a contextual audio head needs the motion frame counts and fps to align its output")
        lengths = list(feature_lengths or [n] * b)
        # one batched call; the head keeps each item's padding out of its attention
        head = self.audio_encoder.forward_frozen(frozen[:, :max(lengths)], lengths)
        return self._align_and_pad([head[i, :lengths[i]] for i in range(b)], n_frames, fps)

    def encode_audio(self, audio: torch.Tensor, n_frames: list[int], fps: float) -> torch.Tensor:
        """Raw 16 kHz audio ``(B, S)`` -> per-frame audio features ``(B, max(n_frames), k*Da)``.

        Cacheable encoders with a frame-wise head align their front-end output before the head
        (exactly what the cached training path does); contextual heads and fine-tuned encoders run
        end to end and are aligned afterwards. Items whose audio covers fewer frames are zero-padded
        at the end.
        """
        return self.features_from_front(self.audio_front(audio), n_frames, fps)

    def audio_front(self, audio: torch.Tensor) -> torch.Tensor:
        """The part of :meth:`encode_audio` that does not depend on the frame rate: encoder frames at 50 Hz.

        The front end of a cacheable encoder (followed by its head when the head is contextual), or
        the whole trainable encoder. Heads at different frame rates share it.
        """
        if self.audio_encoder.cacheable:
            with torch.no_grad():
                front = self.audio_encoder.frontend(audio)
            return self.audio_encoder.forward_frozen(front) if self.audio_encoder.contextual_head else front
        return self.audio_encoder.forward_audio(audio)

    def features_from_front(self, front: torch.Tensor, n_frames: list[int], fps: float) -> torch.Tensor:
        """:meth:`audio_front`'s output ``(B, A, D)`` -> per-frame features ``(B, max(n_frames), k*Da)`` at ``fps``."""
        if not (self.audio_encoder.cacheable and not self.audio_encoder.contextual_head):
            return self._align_and_pad(list(front), n_frames, fps)
        k = self.config.audio_frames_per_frame
        out = []
        for i, t in enumerate(n_frames):
            aligned = align_features(front[i], t, fps)
            aligned = aligned.reshape(aligned.shape[0] * k, -1)
            out.append(self.encode_frozen(aligned[None])[0])
        t_max = max(n_frames)
        return torch.stack([F.pad(o, (0, 0, 0, t_max - o.shape[0])) for o in out])

    @staticmethod
    def _align_and_pad(heads: list[torch.Tensor], n_frames: list[int], fps: float) -> torch.Tensor:
        t_max = max(n_frames)
        out = [align_features(h, t, fps) for h, t in zip(heads, n_frames)]
        return torch.stack([F.pad(o, (0, 0, 0, t_max - o.shape[0])) for o in out])

    # -- denoiser --------------------------------------------------------------------------------
    def forward(
        self,
        x_t: torch.Tensor,
        timesteps: torch.Tensor,
        audio_features: torch.Tensor,
        subject: torch.Tensor | None = None,
        template: torch.Tensor | None = None,
        state: torch.Tensor | None = None,
        return_state: bool = False,
        projected: bool = False,
    ) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        """Predict x0 ``(B, T, C)`` in model space.

        Everything but the GRU acts frame by frame, so a long sequence can be denoised window by
        window: pass the GRU state the previous window ended with (``state``, from
        ``return_state=True``) and the result equals one pass over the whole sequence.

        Args:
            x_t: noisy sample ``(B, T, C)`` in model space.
            timesteps: original training indices ``(B,)`` (float allowed with the sinusoidal embedding).
            audio_features: ``(B, T, k*Da)`` from :meth:`encode_audio` / :meth:`encode_frozen`.
            subject: training-subject indices ``(B,)`` (required when the style embedding is on).
            template: the template in model space ``(B, C)`` (:meth:`model_template`), or None.
            state: initial GRU hidden state ``(layers, B, gru_dim)`` or None (zeros).
            return_state: also return the final GRU hidden state.
            projected: ``audio_features`` already went through :meth:`project_audio`.
        """
        hidden, last_state = self.decode(self.noise_encoder(x_t), timesteps, audio_features, subject, state, projected)
        out = self.output(hidden)
        if template is not None:
            out = out + template.to(out.dtype)[:, None]
        return (out, last_state) if return_state else out

    def project_audio(self, audio_features: torch.Tensor) -> torch.Tensor:
        """The audio features as the GRU's input takes them (``audio_path: project``: a Linear to ``feature_dim``).

        The same at every denoising step: a sampler projects a window's features once and passes
        ``projected=True``."""
        return self.audio_proj(audio_features)

    def decode(self, noise: torch.Tensor, timesteps: torch.Tensor, audio_features: torch.Tensor, subject: torch.Tensor | None = None,
               state: torch.Tensor | None = None, projected: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`forward` from the noise encoder's output ``(B, T, ·)`` up to the output layer: the GRU's
        (style-scaled) hidden states ``(B, T, gru_dim)`` and its final state."""
        b, t = noise.shape[:2]
        audio = audio_features[:, :t] if projected else self.project_audio(audio_features[:, :t])
        time = self.time_embed(timesteps.to(noise.device)).unsqueeze(1).expand(b, t, -1)
        hidden, last_state = self.gru(self.fusion_norm(torch.cat([audio, noise, time], dim=-1)), state)
        if self.style is not None:
            if subject is None:
                raise ValueError("this model is subject-conditioned: pass subject indices")
            hidden = self.style(hidden, subject.to(noise.device))
        return hidden, last_state

    # -- checkpoints -----------------------------------------------------------------------------
    def checkpoint_state(self) -> dict[str, torch.Tensor]:
        """The state dict without a fully frozen pretrained encoder (reloaded from its source)."""
        state = self.state_dict()
        if getattr(self.audio_encoder, "freeze", None) == "all":
            state = {k: v for k, v in state.items() if not k.startswith("audio_encoder.backbone.")}
        return state

    def load_checkpoint_state(self, state: dict[str, torch.Tensor], assign: bool = False) -> None:
        """Load :meth:`checkpoint_state`; ``assign`` adopts the given tensors instead of copying them
        (a model built on the meta device, loaded from a memory-mapped checkpoint, holds one copy).
        TrainingError listing the tensors whose shapes differ when the checkpoint does not fit."""
        from fdtools.errors import TrainingError

        own = self.state_dict()
        differ = [f"{k} {tuple(v.shape)} in the checkpoint vs {tuple(own[k].shape)} in the model"
                  for k, v in state.items() if k in own and hasattr(v, "shape") and tuple(v.shape) != tuple(own[k].shape)]
        if differ:
            raise TrainingError(f"checkpoint does not match the model: {len(differ)} tensor shape(s) differ: " + "; ".join(differ[:5]))
        missing, unexpected = self.load_state_dict(state, strict=False, assign=assign)
        frozen_prefix = "audio_encoder.backbone."
        missing = [k for k in missing if not (k.startswith(frozen_prefix) and getattr(self.audio_encoder, "freeze", None) == "all")]
        if missing or unexpected:
            raise TrainingError(f"checkpoint does not match the model: missing {missing[:5]}, unexpected {unexpected[:5]}")


def build_model(config: ModelConfig, encoder_spec: str = "logmel", encoder_options: dict | None = None) -> FaceDiffuser:
    """A FaceDiffuser with the named audio encoder (``config.audio_dim`` is set from the encoder)."""
    from dataclasses import replace

    from fdtools.audio.encoders import get_encoder

    encoder = get_encoder(encoder_spec, **(encoder_options or {}))
    return FaceDiffuser(replace(config, audio_dim=encoder.dim), encoder)
