"""Generating animation for an audio clip from a training run directory.

``load_run(RUN)`` rebuilds the model from its checkpoint alone (resolved config, normalisation stats,
templates of the training subjects, channel names); ``generate(run, audio)`` encodes the audio *once*
and runs the reverse diffusion chain (ancestral DDPM over all or respaced steps, or DDIM), returning
frames ``(T, C)`` in data space at the run's motion fps.

Unseen subjects are conditioned on a chosen training subject (``subject=``, default: the run's
``unseen_subject``); a vertex model also needs that sequence's neutral template (``template=``), which
defaults to the conditioning subject's template stored in the checkpoint.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from fdtools.audio.encoders import get_encoder
from fdtools.diffusion import make_scheduler
from fdtools.errors import ConfigError
from fdtools.model.config import ModelConfig
from fdtools.model.facediffuser import FaceDiffuser
from fdtools.train.checkpoint import find_checkpoint, load_checkpoint

SAMPLE_RATE = 16_000


@dataclass
class Run:
    """A loaded run: the model in eval mode and the checkpoint's metadata."""

    model: FaceDiffuser
    checkpoint: dict[str, Any]
    path: Path
    device: torch.device

    @property
    def meta(self) -> dict[str, Any]:
        return self.checkpoint["data"]

    @property
    def fps(self) -> float:
        return float(self.meta["fps"])

    @property
    def train_subjects(self) -> list[str]:
        return list(self.meta["train_subjects"])

    @property
    def channel_names(self) -> list[str] | None:
        return self.meta.get("channel_names")


def load_run(run_dir: str | Path, checkpoint: str = "best", device: str | torch.device = "cpu") -> Run:
    """Load ``RUN/best.pt`` (or ``last``, or a checkpoint file) and rebuild its model."""
    path = find_checkpoint(run_dir, checkpoint)
    ckpt = load_checkpoint(path)
    cfg = ModelConfig.from_dict(ckpt["model_config"])
    enc = ckpt["encoder"]
    encoder = get_encoder(enc["spec"], **enc.get("options", {}))
    if encoder.signature() != enc.get("signature"):
        raise ConfigError(f"{path}: the audio encoder {enc['spec']!r} available here differs from the one the run was trained with "
                          f"(signature {encoder.signature()} != {enc.get('signature')})")
    model = FaceDiffuser(cfg, encoder)
    model.load_checkpoint_state(ckpt["model"])
    device = torch.device(device)
    model.to(device).eval()
    return Run(model=model, checkpoint=ckpt, path=path, device=device)


def _frames_for_audio(n_samples: int, fps: float) -> int:
    return max(1, int(n_samples / SAMPLE_RATE * fps))


@torch.no_grad()
def generate(
    run: Run,
    audio: np.ndarray,
    *,
    n_frames: int | None = None,
    subject: str | None = None,
    template: np.ndarray | None = None,
    scheduler: str | None = None,
    steps: int | None = None,
    eta: float | None = None,
    seed: int | None = None,
    return_steps: bool = False,
) -> np.ndarray:
    """Animation frames ``(T, C)`` float32 (data space) for mono 16 kHz ``audio``.

    Args:
        n_frames: frames to generate (default: int(duration * fps)).
        subject: a training subject to condition on (default: the run's unseen_subject).
        template: neutral template ``(V, 3)`` or ``(C,)`` of the target face (vertex runs; default: the
            conditioning subject's stored template).
        scheduler: "ddpm" or "ddim" (default: the pipeline's ``sample.scheduler``).
        steps: reverse steps (default: the pipeline's ``sample.steps``, None = every training step).
        seed: noise seed (default: the pipeline's ``sample.seed``).
    """
    model, device = run.model, run.device
    sample_cfg = run.checkpoint["pipeline"].get("sample", {})
    scheduler = scheduler or sample_cfg.get("scheduler", "ddpm")
    steps = steps if steps is not None else sample_cfg.get("steps")
    eta = eta if eta is not None else sample_cfg.get("eta", 0.0)
    seed = seed if seed is not None else sample_cfg.get("seed", 0)
    audio = np.asarray(audio, dtype=np.float32).reshape(-1)
    if audio.size < 400:
        raise ConfigError(f"audio too short to animate ({audio.size} samples at 16 kHz)")
    fps = run.fps
    t_len = n_frames or _frames_for_audio(audio.size, fps)
    subjects = run.train_subjects
    subject = subject or run.meta.get("unseen_subject") or subjects[0]
    if subject not in subjects:
        raise ConfigError(f"subject {subject!r} is not a training subject of this run ({', '.join(subjects)})")
    subject_idx = torch.tensor([subjects.index(subject)], device=device)

    tmpl = None
    if template is not None:
        tmpl = torch.as_tensor(np.asarray(template, np.float32).reshape(1, -1), device=device)
    elif run.meta.get("templates"):
        stored = run.meta["templates"].get(subject)
        tmpl = stored.reshape(1, -1).to(device) if stored is not None else None
    if model.config.kind == "vertex" and tmpl is None and model.config.resolved_target == "displacement":
        raise ConfigError("a vertex run needs the target face's neutral template (template=...)")
    if tmpl is not None and tmpl.shape[1] != model.config.n_channels:
        raise ConfigError(f"template has {tmpl.shape[1]} values, the model expects {model.config.n_channels}")

    # audio is padded by one encoder receptive field so every frame gets its k encoder frames
    wave = torch.from_numpy(np.pad(audio, (0, 80))).to(device)[None]
    cond = model.encode_audio(wave, [t_len], fps)  # once per utterance
    model_tmpl = model.model_template(tmpl, 1, device)
    if model.config.resolved_target == "absolute" and tmpl is None:
        model_tmpl = None

    sched = make_scheduler(scheduler, run.checkpoint["scheduler"], **({"eta": eta} if scheduler == "ddim" else {}))
    sched.set_timesteps(steps)
    generator = torch.Generator().manual_seed(int(seed))
    x = torch.randn((1, t_len, model.config.n_channels), generator=generator).to(device)
    trajectory = []
    for t in sched.timesteps.tolist():
        x0_hat = model(x, torch.tensor([t], device=device), cond, subject_idx, model_tmpl)
        out = sched.step(x0_hat, t, x, generator=generator)
        x = out.prev_sample
        if return_steps:
            trajectory.append(model.to_data_space(out.pred_original_sample, tmpl)[0].cpu().numpy())
    frames = model.to_data_space(x, tmpl)[0].float().cpu().numpy()
    return np.stack(trajectory) if return_steps else frames
