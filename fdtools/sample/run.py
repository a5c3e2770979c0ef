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
from fdtools.errors import ConfigError, FormatError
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
    _checkpoint_sha256: str = field(default="", repr=False)
    # joint runs: the head this Run samples and the whole joint model (its other heads share the trunk)
    head: str | None = None
    joint_model: Any = field(default=None, repr=False)
    _faces: np.ndarray | None = field(default=None, repr=False)

    # -- metadata ----------------------------------------------------------------------------------
    @property
    def checkpoint_sha256(self) -> str:
        """sha256 of the checkpoint file, hashed on first use (provenance of written predictions), not at load."""
        if not self._checkpoint_sha256:
            self._checkpoint_sha256 = file_sha256(self.path)
        return self._checkpoint_sha256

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

    @property
    def heads(self) -> list[str]:
        """Every head of the joint run this Run belongs to (``[]`` for a single-dataset run)."""
        return list(self.joint_model.head_names) if self.joint_model is not None else []

    def with_head(self, name: str) -> "Run":
        """The Run of another head of the same joint run, sharing the loaded trunk (nothing is reloaded)."""
        if self.joint_model is None:
            raise ConfigError(f"{self.path}: not a joint run (it has no heads)")
        if name not in self.heads:
            raise ConfigError(f"{self.path}: no head {name!r} in this joint run (heads: {', '.join(self.heads)})")
        heads = self.checkpoint["joint"]["heads"]
        ckpt = {**self.checkpoint, "head": name, "pipeline": heads[name]["pipeline"], "model_config": heads[name]["model_config"],
                "data": heads[name]["data"]}
        return Run(model=self.joint_model.head(name), checkpoint=ckpt, path=self.path, device=self.device,
                   _checkpoint_sha256=self._checkpoint_sha256, head=name, joint_model=self.joint_model)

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


def run_heads(run_dir: str | Path, checkpoint: str | None = None) -> list[str]:
    """The heads of a joint run (``[]`` for a single-dataset run)."""
    ckpt = load_checkpoint(find_checkpoint(run_dir, checkpoint or "best"), mmap=True)  # only the metadata is read
    return list(((ckpt.get("joint") or {}).get("heads") or {}))


def _load_encoder(path: Path, ckpt: dict[str, Any], state: dict[str, torch.Tensor]) -> Any:
    """The run's audio encoder; a backbone the checkpoint carries is not loaded from its source again."""
    enc = ckpt["encoder"]
    options = dict(enc.get("options", {}))
    if enc["spec"].partition(":")[0] in ("hubert", "wav2vec2") and any(f".{k}".find(".audio_encoder.backbone.") >= 0 for k in state):
        options["pretrained"] = False
    encoder = get_encoder(enc["spec"], **options)
    if encoder.signature() != enc.get("signature"):
        raise ConfigError(f"{path}: the audio encoder {enc['spec']!r} available here differs from the one the run was trained with "
                          f"(signature {encoder.signature()} != {enc.get('signature')})")
    return encoder


def _joint_head(path: Path, ckpt: dict[str, Any], head: str | None) -> tuple[FaceDiffuser, dict[str, Any], Any]:
    """(the head's model, the checkpoint as a single-dataset checkpoint of that head, the joint model)."""
    from fdtools.model.joint import JointFaceDiffuser

    heads = ckpt["joint"]["heads"]
    if head is None:
        raise ConfigError(f"{path}: a joint run with heads {', '.join(heads)}; choose one (--head NAME, or --all-heads)")
    if head not in heads:
        raise ConfigError(f"{path}: no head {head!r} in this joint run (heads: {', '.join(heads)})")
    configs = {n: ModelConfig.from_dict(h["model_config"]) for n, h in heads.items()}
    joint = JointFaceDiffuser(configs, _load_encoder(path, ckpt, ckpt["model"]), {n: h["data"]["train_subjects"] for n, h in heads.items()},
                              style=bool(ckpt["joint"]["style"]))
    try:
        joint.load_checkpoint_state(ckpt.pop("model"))
    except ValueError as err:
        raise ConfigError(f"{path}: {err}") from err
    single = {**ckpt, "head": head, "joint_pipeline": ckpt["pipeline"], "pipeline": heads[head]["pipeline"],
              "model_config": heads[head]["model_config"], "data": heads[head]["data"]}
    return joint.head(head), single, joint


def _check_finite_weights(model: torch.nn.Module, path: Path) -> None:
    """FormatError naming the checkpoint and the first weight holding NaN/Inf (a diverged run samples NaN)."""
    for name, tensor in list(model.named_parameters()) + list(model.named_buffers()):
        if tensor.is_floating_point() and tensor.device.type != "meta" and not _all_finite(tensor):
            bad = int((~torch.isfinite(tensor)).sum())
            raise FormatError(path, f"weight {name} holds {bad} NaN/Inf value(s) of {tensor.numel()}: the run diverged; sample another checkpoint")


FINITE_CHECK_ELEMENTS = 1 << 20


def _all_finite(tensor: torch.Tensor) -> bool:
    """``torch.isfinite(tensor).all()`` a million elements at a time: on a whole BIWI-size layer, isfinite's
    temporaries (an absolute-value copy and masks) would cost more memory than the layer itself."""
    flat = tensor.detach().reshape(-1)
    return all(bool(torch.isfinite(flat[i:i + FINITE_CHECK_ELEMENTS]).all()) for i in range(0, flat.numel(), FINITE_CHECK_ELEMENTS))


def load_run(run_dir: str | Path, checkpoint: str | None = None, device: str | torch.device = "cpu", head: str | None = None) -> Run:
    """Load ``RUN/best.pt`` or ``RUN/last.pt`` (``None``: the pipeline's ``sample.checkpoint``, else best).

    ``checkpoint`` may also name a ``.pt`` file. A joint run (``fdtools.train.joint``) needs ``head``:
    the Run of that head is an ordinary single-dataset run (its dataset, subjects, channels,
    pipeline), so sampling and evaluation use it unchanged; ``run.joint_model`` holds every head.
    """
    path = find_checkpoint(run_dir, checkpoint or "best")
    ckpt = load_checkpoint(path, mmap=True)
    if checkpoint is None:  # honour the pipeline's own choice (the reference samples the last epoch)
        wanted = ((ckpt.get("pipeline") or {}).get("sample") or {}).get("checkpoint")
        if wanted in ("best", "last") and path.name != f"{wanted}.pt":
            alternative = find_checkpoint(run_dir, wanted)
            if alternative.name == f"{wanted}.pt":
                path, ckpt = alternative, load_checkpoint(alternative, mmap=True)
    joint = None
    if "joint" in ckpt:
        for key in ("encoder", "model", "scheduler", "pipeline"):
            if key not in ckpt:
                raise ConfigError(f"{path}: checkpoint lacks {key!r}; was it written by fdtools train?")
        model, ckpt, joint = _joint_head(path, ckpt, head)
    else:
        if head is not None:
            raise ConfigError(f"{path}: not a joint run (it has no heads); sample it without --head")
        for key in ("model_config", "encoder", "model", "data", "scheduler", "pipeline"):
            if key not in ckpt:
                raise ConfigError(f"{path}: checkpoint lacks {key!r}; was it written by fdtools train?")
        cfg = ModelConfig.from_dict(ckpt["model_config"])
        state = ckpt.pop("model")
        encoder = _load_encoder(path, ckpt, state)
        # One copy of the weights: layers the checkpoint carries are built on the meta device and adopt
        # the memory-mapped tensors; only a fully frozen backbone (left out of checkpoints) is loaded.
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
    loaded = joint if joint is not None else model
    _check_finite_weights(loaded, path)
    loaded.to(device).eval()
    for param in loaded.parameters():
        param.requires_grad_(False)
    return Run(model=model, checkpoint=ckpt, path=path, device=device, head=head, joint_model=joint)
