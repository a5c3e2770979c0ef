"""``TrainConfig``: optimisation, data windows, validation and checkpointing of ``fdtools train``."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

from fdtools.errors import ConfigError
from fdtools.pipeline.choices import require_choice

LOSSES = ("huber", "mse", "l1")
LR_SCHEDULES = ("constant", "cosine")
AMP_MODES = ("auto", "off", "bf16", "fp16")
WINDOW_SAMPLING = ("proportional", "one")
SUBJECT_ORDERS = ("sorted", "listed")
UNSEEN_CONDITIONS = ("one", "all")


@dataclass
class TrainConfig:
    """How to train one FaceDiffuser model (reference values in the comments)."""

    # passes over the training split (reference: 50 -> 51 passes for vertex data, paper: 100 for rigs)
    epochs: int = 50
    # sequences (random windows) per optimizer step (reference: 1)
    batch_size: int = 8
    # Adam (reference: Adam, lr 1e-4, no weight decay, no clipping)
    lr: float = 1e-4
    # "constant" (reference) or "cosine": lr at the first step, decaying toward 0 by the run's last step
    # (by optimizer step, so a run resumed with the same epochs continues the same curve)
    lr_schedule: str = "constant"
    weight_decay: float = 0.0
    grad_clip: float | None = None
    # random training windows in motion frames; None trains on whole sequences (reference)
    window_frames: int | None = 150
    # loss on x0 in model space: "huber" (reference: HuberLoss, delta 1), "mse", "l1"
    loss: str = "huber"
    huber_delta: float = 1.0
    # run-wide seed: model init, window choice, diffusion t and noise
    seed: int = 0
    # DataLoader worker processes (each opens the store itself)
    num_workers: int = 0
    # validation loss at these many fixed, evenly spaced timesteps with fixed noise seeds
    val_timesteps: int = 4
    # frames per validation sequence (its first window, fixed)
    val_max_frames: int = 300
    # the training subject that conditions sequences of unseen subjects (None: the first one)
    unseen_subject: str | None = None
    # validation of unseen subjects: "one" = conditioned on unseen_subject (fdtools default);
    # "all" = the loss averaged over every training-subject condition (reference)
    val_unseen_conditions: str = "one"
    # one-hot index order of the training subjects: "sorted" names (fdtools default) or "listed" =
    # the order the split scheme lists them (reference, e.g. Multiface ids 2 3 6 7 9 10 11 12 13)
    subject_order: str = "sorted"
    # motion frame rate to train at; None = the dataset's native fps. Must divide it (VOCASET 60 -> 30)
    motion_fps: float | None = None
    # mixed precision (torch.autocast) on CUDA: "auto" = "fp16" with a GradScaler, "bf16", "off"
    # (reference: fp32, i.e. "off"); the CPU always runs float32
    amp: str = "auto"
    # "auto" (cuda when available), "cpu", "cuda", "cuda:1", ...
    device: str = "auto"
    # stop an epoch after this many optimizer steps (None: the whole split); for quick demos
    max_steps_per_epoch: int | None = None
    # random windows drawn from each take per epoch: "proportional" = take length / window length
    # (rounded, at least 1), so a 10-minute BEAT conversation is not seen as often as a 5 s clip;
    # "one" = one window per take (reference: one whole sequence per step)
    windows_per_take: str = "proportional"
    # also write the curves as TensorBoard events to RUN/tensorboard (next to metrics.jsonl);
    # needs the tensorboard package: pip install 'fdtools[tensorboard]'
    tensorboard: bool = False

    def __post_init__(self) -> None:
        for name in ("epochs", "batch_size", "val_timesteps", "val_max_frames"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"train.{name} must be >= 1, got {getattr(self, name)}")
        if self.window_frames is not None and self.window_frames < 2:
            raise ConfigError(f"train.window_frames must be >= 2 or null, got {self.window_frames}")
        if self.lr <= 0:
            raise ConfigError(f"train.lr must be positive, got {self.lr}")
        require_choice("train.windows_per_take", self.windows_per_take, WINDOW_SAMPLING)
        require_choice("train.subject_order", self.subject_order, SUBJECT_ORDERS)
        require_choice("train.val_unseen_conditions", self.val_unseen_conditions, UNSEEN_CONDITIONS)
        require_choice("train.loss", self.loss, LOSSES)
        require_choice("train.lr_schedule", self.lr_schedule, LR_SCHEDULES)
        require_choice("train.amp", self.amp, AMP_MODES)
        if self.num_workers < 0:
            raise ConfigError(f"train.num_workers must be >= 0, got {self.num_workers}")
        if self.motion_fps is not None and self.motion_fps <= 0:
            raise ConfigError(f"train.motion_fps must be positive, got {self.motion_fps}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "TrainConfig":
        unknown = sorted(set(data) - {f.name for f in fields(cls)})
        if unknown:
            raise ConfigError(f"unknown train option(s): {', '.join(unknown)}")
        return cls(**data)
