"""``ModelConfig``: every architecture switch of FaceDiffuser, with the reference behaviour selectable.

V-FaceDiffuser (vertex data) and B-FaceDiffuser (rig / blendshape data) are one model class; the
fields below switch between them. Fields marked *derived* are filled from the dataset when a pipeline
is resolved (``fdtools.pipeline``) and are saved with every checkpoint.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

from fdtools.errors import ConfigError

NOISE_ENCODERS = ("auto", "conv_pool", "mlp", "linear", "none")
TIMESTEP_EMBEDDINGS = ("sinusoidal", "onehot")
TARGETS = ("auto", "absolute", "displacement")
NORMALIZATIONS = ("none", "standardize", "minmax")
OUTPUT_INITS = ("zero", "default", "normal")
STYLES = ("auto", "onehot", "none")
AUDIO_PATHS = ("project", "raw")


@dataclass
class ModelConfig:
    """Architecture of a FaceDiffuser denoiser (x0 predictor)."""

    # width L of the audio, noise and timestep embeddings (reference: 512 BIWI, 256 others)
    feature_dim: int = 256
    # how audio features enter the GRU: "project" = Linear(k*Da, L) first (fdtools default; reference
    # V-FaceDiffuser); "raw" = the k*Da features concatenated as they are (reference B-FaceDiffuser:
    # BEAT 1536 + 51 + 256 = 1843, UUDaMM 1536 + 192 + 512 = 2240 GRU inputs)
    audio_path: str = "project"
    # GRU hidden size and depth (reference: 2 layers; UUDaMM 4)
    gru_dim: int = 256
    gru_layers: int = 2
    # dropout between GRU layers (reference 0.3)
    dropout: float = 0.3
    # "conv_pool" = reference V-FaceDiffuser noise encoder (Linear(C, 2L) -> Conv1d(k=9) along the
    # *feature* axis -> ReLU -> MaxPool(2) -> ReLU); "mlp" = 2 linear layers; "linear"; "none" = raw x_t
    # (B-FaceDiffuser); "auto" = conv_pool for vertex data, none for rig data
    noise_encoder: str = "auto"
    noise_kernel_size: int = 9
    # "sinusoidal" (continuous, respacing-safe; MDM/FaceDiffDamm style MLP) or "onehot" (reference
    # FaceDiff/FaceDiffBeat: one-hot(T) -> Linear -> Mish)
    timestep_embedding: str = "sinusoidal"
    # LayerNorm over the fused [audio, noise, time] vector (reference: on, except FaceDiffDamm)
    fusion_norm: bool = True
    # subject style: "onehot" = element-wise product of the GRU output with Linear(one-hot) (reference,
    # vertex data); "none"; "auto" = onehot for vertex data with > 1 training subject, else none
    style: str = "auto"
    # "displacement" = frames minus the subject template (the paper's wording); "absolute" = raw
    # coordinates (the reference code); "auto" = displacement for vertex data, absolute for rig data
    target: str = "auto"
    # "standardize" = per-channel (x - mean) / std with the store statistics (fdtools default);
    # "none" = raw values (reference vertex and BEAT models); "minmax" = per-channel min-max to [-1, 1]
    # over the training split (reference UUDaMM: scikit-learn MinMaxScaler(feature_range=(-1, 1)))
    normalize: str = "standardize"
    # std floor, as a fraction of the mean channel std, so near-static channels are not blown up
    std_floor: float = 0.05
    # output layer init: "zero" (reference V-FaceDiffuser, so x0_hat starts at the template),
    # "default" (reference FaceDiffBeat), "normal" (reference FaceDiffDamm N(0, 1))
    output_init: str = "zero"
    # -- derived from the dataset / audio encoder ------------------------------------------------
    kind: str = "vertex"  # "vertex" | "rig"
    n_channels: int = 0  # C (vertex: 3V)
    n_subjects: int = 0  # training subjects covered by the style embedding
    audio_dim: int = 0  # encoder head width per 50 Hz frame
    audio_frames_per_frame: int = 2  # k, see fdtools.audio.align
    diffusion_steps: int = 1000  # T, needed by the one-hot timestep embedding

    def __post_init__(self) -> None:
        for name, allowed in (("noise_encoder", NOISE_ENCODERS), ("timestep_embedding", TIMESTEP_EMBEDDINGS), ("target", TARGETS),
                              ("normalize", NORMALIZATIONS), ("output_init", OUTPUT_INITS), ("style", STYLES), ("audio_path", AUDIO_PATHS),
                              ("kind", ("vertex", "rig"))):
            if getattr(self, name) not in allowed:
                raise ConfigError(f"model.{name} must be one of {', '.join(allowed)}, got {getattr(self, name)!r}")
        for name in ("feature_dim", "gru_dim", "gru_layers", "audio_frames_per_frame", "diffusion_steps", "noise_kernel_size"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"model.{name} must be >= 1, got {getattr(self, name)}")
        if not 0 <= self.dropout < 1:
            raise ConfigError(f"model.dropout must be in [0, 1), got {self.dropout}")
        if self.noise_kernel_size % 2 == 0:
            raise ConfigError(f"model.noise_kernel_size must be odd, got {self.noise_kernel_size}")

    # -- resolved switches -------------------------------------------------------------------------
    @property
    def resolved_noise_encoder(self) -> str:
        if self.noise_encoder != "auto":
            return self.noise_encoder
        return "conv_pool" if self.kind == "vertex" else "none"

    @property
    def resolved_target(self) -> str:
        if self.target != "auto":
            return self.target
        return "displacement" if self.kind == "vertex" else "absolute"

    @property
    def uses_style(self) -> bool:
        if self.style == "auto":
            return self.kind == "vertex" and self.n_subjects > 1
        return self.style == "onehot"

    def validate(self) -> None:
        """Cross-field checks, once the derived fields are filled."""
        if self.n_channels < 1:
            raise ConfigError("model.n_channels is not set (resolve the config against a dataset first)")
        if self.audio_dim < 1:
            raise ConfigError("model.audio_dim is not set (resolve the config against an audio encoder first)")
        if self.uses_style and self.n_subjects < 1:
            raise ConfigError("model.style = onehot needs at least one training subject")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "ModelConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"unknown model option(s): {', '.join(unknown)}")
        return cls(**data)
