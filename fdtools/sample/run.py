"""A trained run, loaded for sampling: ``load_run(RUN)`` and :class:`Run`.

A run directory holds everything sampling needs (see :mod:`fdtools.train.checkpoint`): the resolved
pipeline, the model configuration and weights, the diffusion schedule, the audio encoder's identity,
the normalisation statistics, channel names, topology, regions and the training subjects' templates.
Only what inference needs stays in memory: the optimizer state and the raw state dict are dropped
once the model holds the weights.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from fdtools.audio.encoders import get_encoder
from fdtools.errors import ConfigError
from fdtools.model.config import ModelConfig
from fdtools.model.facediffuser import FaceDiffuser
from fdtools.train.checkpoint import find_checkpoint, load_checkpoint

SAMPLE_RATE = 16_000


def file_sha256(path: Path, chunk: int = 1 << 22) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while block := handle.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def config_hash(pipeline: dict[str, Any]) -> str:
    """sha256 of the resolved pipeline (sorted JSON): two runs with equal hashes share every setting."""
    return hashlib.sha256(json.dumps(pipeline, sort_keys=True, default=str).encode()).hexdigest()


@dataclass
class Run:
    """A loaded run: the model in eval mode and the checkpoint's metadata (weights excluded)."""

    model: FaceDiffuser
    checkpoint: dict[str, Any]
    path: Path
    device: torch.device
    checkpoint_sha256: str = ""
    _faces: np.ndarray | None = field(default=None, repr=False)

    # -- metadata ----------------------------------------------------------------------------------
    @property
    def meta(self) -> dict[str, Any]:
        return self.checkpoint["data"]

    @property
    def run_dir(self) -> Path:
        return self.path.parent

    @property
    def pipeline(self) -> dict[str, Any]:
        return self.checkpoint["pipeline"]

    @property
    def sample_defaults(self) -> dict[str, Any]:
        return dict(self.pipeline.get("sample") or {})

    @property
    def config_hash(self) -> str:
        return config_hash(self.pipeline)

    kind = property(lambda self: str(self.meta["kind"]))
    fps = property(lambda self: float(self.meta["fps"]))
    dataset = property(lambda self: str(self.meta["dataset"]))
    units = property(lambda self: self.meta.get("units", "unknown"))
    n_channels = property(lambda self: int(self.model.config.n_channels))
    train_subjects = property(lambda self: list(self.meta["train_subjects"]))
    channel_names = property(lambda self: self.meta.get("channel_names"))
    channel_groups = property(lambda self: dict(self.meta.get("channel_groups") or {}))
    topology_id = property(lambda self: self.meta.get("topology_id"))

    @property
    def default_subject(self) -> str:
        return self.meta.get("unseen_subject") or self.train_subjects[0]

    @property
    def templates(self) -> dict[str, np.ndarray]:
        """Training subjects' neutral templates ``(V, 3)`` (vertex runs; empty for rigs)."""
        if self.kind != "vertex":
            return {}
        return {s: np.asarray(t, np.float32).reshape(-1, 3) for s, t in (self.meta.get("templates") or {}).items()}

    @property
    def regions(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v, np.int64) for k, v in (self.meta.get("regions") or {}).items()}

    @property
    def faces(self) -> np.ndarray | None:
        """Triangles of the run's topology: from the checkpoint, else from the training store if it is still there."""
        if self._faces is None and self.kind == "vertex":
            stored = self.meta.get("faces")
            if stored is not None:
                self._faces = np.asarray(stored, np.int64)
            else:
                self._faces = _faces_from_training_store(self.meta)
        return self._faces

    def check_subject(self, subject: str) -> str:
        if subject not in self.train_subjects:
            raise ConfigError(f"subject {subject!r} is not a training subject of this run; valid: {', '.join(self.train_subjects)}")
        return subject

    def check_template(self, template: np.ndarray, where: str = "template") -> np.ndarray:
        """A neutral face ``(V, 3)`` or ``(3V,)`` as ``(C,)`` float32, checked against the run's topology."""
        values = np.asarray(template, np.float32).reshape(-1)
        if self.kind != "vertex":
            raise ConfigError(f"{where}: this run animates rig channels; templates apply to vertex runs only")
        if values.size != self.n_channels:
            raise ConfigError(f"{where}: {values.size // 3} vertices, the run's topology has {self.n_channels // 3}"
                              + (f" ({self.topology_id})" if self.topology_id else ""))
        if not np.isfinite(values).all():
            raise ConfigError(f"{where}: holds NaN or Inf coordinates")
        return values

    # -- sampling (see fdtools.sample.engine) ------------------------------------------------------
    def sample(self, audio: np.ndarray, **options: Any) -> np.ndarray:
        """K samples ``(K, T, C)`` for one condition; see :func:`fdtools.sample.engine.sample_clip`."""
        from fdtools.sample.engine import sample_clip

        subject = options.pop("subject", None)
        out = sample_clip(self, audio, subjects=[subject], **options)
        return out[0]

    def sample_conditions(self, audio: np.ndarray, subjects: list[str], **options: Any) -> np.ndarray:
        """``(S, K, T, C)``: K samples under each of ``subjects``, batched through the denoiser."""
        from fdtools.sample.engine import sample_clip

        return sample_clip(self, audio, subjects=subjects, **options)

    def stream(self, **options: Any):
        """A :class:`fdtools.sample.stream.StreamingSampler`: feed audio chunks, receive frames."""
        from fdtools.sample.stream import StreamingSampler

        return StreamingSampler(self, **options)


def _faces_from_training_store(meta: dict[str, Any]) -> np.ndarray | None:
    try:
        from fdtools.store import open_store

        return open_store(meta["store_path"])[meta["dataset"]].faces
    except Exception:  # the store moved or is gone: faces are optional in an animation store
        return None


def _check_materialised(model: torch.nn.Module, path: Path) -> None:
    meta = [name for name, t in list(model.named_parameters()) + list(model.named_buffers()) if t.is_meta]
    if meta:
        raise ConfigError(f"{path}: checkpoint lacks weights for {', '.join(meta[:5])}")


def load_run(run_dir: str | Path, checkpoint: str | None = None, device: str | torch.device = "cpu") -> Run:
    """Load ``RUN/best.pt`` or ``RUN/last.pt`` (``None``: the pipeline's ``sample.checkpoint``, else best).

    ``checkpoint`` may also name a ``.pt`` file.
    """
    path = find_checkpoint(run_dir, checkpoint or "best")
    ckpt = load_checkpoint(path, mmap=True)
    if checkpoint is None:  # honour the pipeline's own choice (the reference samples the last epoch)
        wanted = ((ckpt.get("pipeline") or {}).get("sample") or {}).get("checkpoint")
        if wanted in ("best", "last") and path.name != f"{wanted}.pt":
            alternative = find_checkpoint(run_dir, wanted)
            if alternative.name == f"{wanted}.pt":
                path, ckpt = alternative, load_checkpoint(alternative, mmap=True)
    for key in ("model_config", "encoder", "model", "data", "scheduler", "pipeline"):
        if key not in ckpt:
            raise ConfigError(f"{path}: checkpoint lacks {key!r}; was it written by fdtools train?")
    cfg = ModelConfig.from_dict(ckpt["model_config"])
    enc = ckpt["encoder"]
    state = ckpt.pop("model")
    # One copy of the weights: layers the checkpoint carries are built on the meta device and adopt
    # the memory-mapped tensors; only a fully frozen backbone (left out of checkpoints) is loaded.
    options = dict(enc.get("options", {}))
    if enc["spec"].partition(":")[0] in ("hubert", "wav2vec2") and any(k.startswith("audio_encoder.backbone.") for k in state):
        options["pretrained"] = False
    encoder = get_encoder(enc["spec"], **options)
    if encoder.signature() != enc.get("signature"):
        raise ConfigError(f"{path}: the audio encoder {enc['spec']!r} available here differs from the one the run was trained with "
                          f"(signature {encoder.signature()} != {enc.get('signature')})")
    with torch.device("meta"):
        model = FaceDiffuser(cfg, encoder)
    try:
        model.load_checkpoint_state(state, assign=True)
    except ValueError as err:
        raise ConfigError(f"{path}: {err}") from err
    _check_materialised(model, path)
    del state
    ckpt.pop("optimizer", None)  # inference keeps one copy of the weights: the model's
    ckpt.pop("rng", None)
    device = torch.device(device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError("--device cuda: no CUDA device is available here")
    model.to(device).eval()
    for param in model.parameters():
        param.requires_grad_(False)
    return Run(model=model, checkpoint=ckpt, path=path, device=device, checkpoint_sha256=file_sha256(path))
