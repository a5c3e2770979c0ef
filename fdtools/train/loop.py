"""The training loop of ``fdtools train``: batched, windowed, seeded, resumable, DDP-ready.

One optimizer step: draw t ~ U{0..T-1} and Gaussian noise per sequence (from a seeded generator),
noise the model-space target x0, predict x0_hat from (x_t, t, audio, subject, template), and take the
masked loss over real frames only (Huber by default, as the reference). Audio is encoded once per
step from cached front-end features (or from raw audio for fine-tuned encoders), never per
denoising step.

Each epoch ends with a validation loss at a *fixed* set of timesteps and fixed noise seeds (so it is
comparable between epochs), ``RUN/last.pt`` (always) and ``RUN/best.pt`` (lowest validation loss,
or training loss without a validation split), and one JSON line in ``RUN/metrics.jsonl``.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from fdtools.audio.align import frames_per_motion_frame
from fdtools.audio.encoders import get_encoder
from fdtools.audio.features import ensure_features
from fdtools.diffusion import DDPMScheduler
from fdtools.errors import ConfigError, SplitError, StoreError, TrainingError
from fdtools.model.facediffuser import FaceDiffuser
from fdtools.pipeline import Pipeline
from fdtools.pipeline.train_config import TrainConfig
from fdtools.train import checkpoint as ckpt_io
from fdtools.splits import member_name
from fdtools.train.data import DataSpec, WindowDataset, collate, frame_stride, resolve_split, windows_per_member
from fdtools.train.subjects import order_training_subjects, validation_conditions
from fdtools.train.distributed import DistInfo, all_reduce_sum, barrier, epoch_indices, init_distributed, shutdown

Reporter = Callable[[str, dict[str, Any]], None]
log = logging.getLogger(__name__)


def tensorboard_writer(run_dir: Path) -> Any:
    """A TensorBoard SummaryWriter logging to ``RUN/tensorboard`` (``train.tensorboard: true``)."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        raise ConfigError("train.tensorboard needs the tensorboard package: pip install 'fdtools[tensorboard]'") from None
    return SummaryWriter(log_dir=str(run_dir / "tensorboard"))


class DenoiserStep(nn.Module):
    """Audio encoding + denoising in one ``forward`` (so DDP sees every trainable parameter)."""

    def __init__(self, model: FaceDiffuser) -> None:
        super().__init__()
        self.model = model

    def forward(self, x_t: torch.Tensor, t: torch.Tensor, batch: dict[str, Any], template: torch.Tensor | None) -> torch.Tensor:
        if "audio_features" in batch:
            cond = self.model.encode_frozen(batch["audio_features"], batch["lengths"].tolist(), batch["fps"], batch.get("feature_lengths"))
        else:
            cond = self.model.encode_audio(batch["audio"], [x_t.shape[1]] * x_t.shape[0], batch["fps"])
        return self.model(x_t, t, cond, batch["subject"], template)


def masked_loss(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor, kind: str, delta: float = 1.0) -> torch.Tensor:
    """Mean of the element-wise loss over real frames and all channels."""
    if kind == "huber":
        elem = F.huber_loss(pred, target, reduction="none", delta=delta)
    elif kind == "mse":
        elem = (pred - target) ** 2
    else:
        elem = (pred - target).abs()
    weights = mask.to(elem.dtype)[..., None]
    return (elem * weights).sum() / (weights.sum() * elem.shape[-1]).clamp(min=1)


def normalization_stats(ds: Any, target: str, normalize: str, std_floor: float, train_members: list[str] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per-channel (mean, std) of the training target over the training sequences only.

    Statistics of held-out sequences must not leak into the model, so they are streamed from the
    training split's takes (whole takes, also for windowed members); without members, the store's
    all-frames statistics are used.
    """
    c = ds.n_channels
    if normalize == "none":
        return np.zeros(c, np.float32), np.ones(c, np.float32)
    if train_members:
        stats = ds.compute_stats([member_name(m) for m in train_members], displacement=target == "displacement")
    else:
        stats = ds.stats_displacement if target == "displacement" else ds.stats
    if not stats:
        raise StoreError(f"{ds.name}: the store has no {'displacement ' if target == 'displacement' else ''}statistics to standardise with")
    if normalize == "minmax":  # (x - mid) / half_range maps [min, max] to [-1, 1]; constant channels keep scale 1
        lo, hi = np.asarray(stats["min"], np.float64), np.asarray(stats["max"], np.float64)
        half = (hi - lo) / 2
        return ((hi + lo) / 2).astype(np.float32), np.where(half > 1e-12, half, 1.0).astype(np.float32)
    mean, std = np.asarray(stats["mean"], np.float64), np.asarray(stats["std"], np.float64)
    scale = float(std.mean())
    floor = std_floor * scale if scale > 0 else 1.0
    return mean.astype(np.float32), np.maximum(std, max(floor, 1e-8)).astype(np.float32)


def _bad_items(batch: dict[str, Any]) -> list[str]:
    """Names of the batch items whose frames hold NaN/Inf."""
    finite = torch.isfinite(batch["frames"].reshape(batch["frames"].shape[0], -1)).all(dim=1)
    return [str(name) for name, ok in zip(batch["names"], finite.tolist()) if not ok][:5]


def _pick_dataset(store: Any, name: str | None) -> Any:
    if name is not None:
        if name not in store.datasets:
            raise StoreError(f"{store.path}: no dataset {name!r} (datasets: {', '.join(store.datasets) or 'none'})")
        return store[name]
    if len(store.datasets) != 1:
        raise ConfigError(f"{store.path} holds {len(store.datasets)} datasets ({', '.join(store.datasets)}); name one with --dataset or the pipeline's `dataset`")
    return store[store.datasets[0]]


def _autocast(device: torch.device, amp: str) -> tuple[Any, torch.amp.GradScaler | None]:
    """(autocast dtype, grad scaler) for the device; "auto" is fp16 + GradScaler, which cuDNN's GRU supports everywhere."""
    if device.type != "cuda" or amp == "off":
        return None, None
    if amp == "bf16":
        return torch.bfloat16, None
    return torch.float16, torch.amp.GradScaler("cuda")


def _to(batch: dict[str, Any], device: torch.device) -> dict[str, Any]:
    return {k: (v.to(device, non_blocking=True) if isinstance(v, torch.Tensor) else v) for k, v in batch.items()}


def scheduled_lr(cfg: TrainConfig, step: int, total_steps: int) -> float:
    """The learning rate of optimizer step ``step`` (0-based) of ``total_steps`` under ``train.lr_schedule``."""
    if cfg.lr_schedule == "constant":
        return cfg.lr
    return cfg.lr * 0.5 * (1.0 + math.cos(math.pi * min(step, total_steps) / max(total_steps, 1)))


def set_lr(optimizer: torch.optim.Optimizer, lr: float) -> None:
    for group in optimizer.param_groups:
        group["lr"] = lr


def optimizer_step(optimizer: torch.optim.Optimizer, scaler: Any, loss: torch.Tensor, parameters: Any, grad_clip: float | None) -> None:
    """Backward, optional gradient clipping and one optimiser step (through the AMP grad scaler when on)."""
    optimizer.zero_grad(set_to_none=True)
    if scaler is not None:
        scaler.scale(loss).backward()
        scaler.unscale_(optimizer)
    else:
        loss.backward()
    if grad_clip is not None:
        torch.nn.utils.clip_grad_norm_(parameters, grad_clip)
    if scaler is not None:
        scaler.step(optimizer)
        scaler.update()
    else:
        optimizer.step()


class Trainer:
    """Holds the resolved state of one run; ``fit()`` trains it."""

    def __init__(self, pipeline: Pipeline, store_path: str | Path, out_dir: str | Path, *, dataset: str | None = None,
                 resume: bool = False, reporter: Reporter | None = None, dist_info: DistInfo | None = None) -> None:
        from fdtools.store import open_store

        self.pipeline, self.cfg = pipeline, pipeline.train
        self.store_path, self.out_dir = str(store_path), Path(out_dir)
        self.reporter = reporter or (lambda event, data: None)
        self.dist = dist_info or init_distributed(self.cfg.device)
        self.device = self.dist.device
        resume_ckpt = self._resume_checkpoint() if resume else None

        store = open_store(self.store_path, mode="r")
        ds = _pick_dataset(store, dataset or pipeline.dataset)
        self.ds_name = ds.name
        self.stride = frame_stride(ds.fps, self.cfg.motion_fps)
        self.fps = ds.fps / self.stride
        split = pipeline.split
        self.train_members = resolve_split(ds, split.scheme, split.train)
        self.val_members = resolve_split(ds, split.scheme, split.val) if split.val else []
        if not self.train_members:
            raise SplitError(f"{ds.name}: split {split.scheme}/{split.train} is empty")
        subjects = order_training_subjects(sorted({ds.row(member_name(m))["subject"] for m in self.train_members}),
                                           ds.split_info(split.scheme), self.cfg.subject_order,
                                           lambda message: self.reporter("warning", {"message": message}))
        self.train_subjects = subjects
        fallback = self.cfg.unseen_subject or subjects[0]
        if fallback not in subjects:
            raise ConfigError(f"train.unseen_subject {fallback!r} is not a training subject ({', '.join(subjects)})")

        torch.manual_seed(self.cfg.seed)  # identical initial weights on every rank
        encoder = get_encoder(pipeline.audio.encoder, **pipeline.audio.options)
        feature_key = None
        if encoder.cacheable and pipeline.audio.cache:
            if self.dist.is_main:
                feature_key = ensure_features(self.store_path, ds.name, encoder, on_sequence=lambda n: self.reporter("feature", {"name": n}))
            barrier(self.dist)
            if not self.dist.is_main:
                feature_key = ensure_features(self.store_path, ds.name, encoder, compute_missing=False)
            store = open_store(self.store_path, mode="r")
            ds = store[self.ds_name]
        self.feature_key = feature_key

        if resume_ckpt is not None:
            from fdtools.model.config import ModelConfig

            model_cfg = ModelConfig.from_dict(resume_ckpt["model_config"])
        else:
            model_cfg = replace(
                pipeline.model, kind=ds.kind, n_channels=ds.n_channels, n_subjects=len(subjects), audio_dim=encoder.dim,
                audio_frames_per_frame=frames_per_motion_frame(self.fps), diffusion_steps=int(pipeline.diffusion["num_train_timesteps"]),
            )
        self.model_cfg = model_cfg
        self.model = FaceDiffuser(model_cfg, encoder).to(self.device)
        mean, std = normalization_stats(ds, model_cfg.resolved_target, model_cfg.normalize, model_cfg.std_floor, self.train_members)
        if not (np.isfinite(mean).all() and np.isfinite(std).all()):
            raise TrainingError(f"{ds.name}: the training split's frames hold NaN/Inf values; run `fdtools validate {self.store_path}`")
        self.model.set_normalization(torch.from_numpy(mean), torch.from_numpy(std))
        self.scheduler = DDPMScheduler.from_config(pipeline.diffusion)
        self.step_module: nn.Module = DenoiserStep(self.model)
        if self.dist.enabled:
            self.step_module = nn.parallel.DistributedDataParallel(
                self.step_module, device_ids=[self.device.index] if self.device.type == "cuda" else None)
        params = [p for p in self.model.parameters() if p.requires_grad]
        self.optimizer = torch.optim.Adam(params, lr=self.cfg.lr, weight_decay=self.cfg.weight_decay)
        self.autocast_dtype, self.scaler = _autocast(self.device, self.cfg.amp)
        self.generator = torch.Generator().manual_seed(self.cfg.seed * 1000 + self.dist.rank)
        self.data_meta = self._data_meta(ds, store)
        subject_index = {s: i for i, s in enumerate(subjects)}
        common = dict(store_path=self.store_path, dataset=self.ds_name, subject_index=subject_index,
                      fallback_subject=subject_index[fallback], stride=self.stride, feature_key=feature_key, seed=self.cfg.seed,
                      raw_cached_frames=encoder.contextual_head)
        train_items = windows_per_member(ds, self.train_members, self.cfg.window_frames, self.stride, self.cfg.windows_per_take)
        self.train_data = WindowDataset(DataSpec(members=train_items, window_frames=self.cfg.window_frames, **common))
        self.val_data = WindowDataset(DataSpec(members=self.val_members, fixed_windows=True, max_frames=self.cfg.val_max_frames, **common))
        self.total_steps = self.cfg.epochs * self.batches_per_epoch()
        self.start_epoch, self.global_step = 0, 0
        self.best: dict[str, Any] = {"metric": "val_loss" if self.val_members else "train_loss", "value": None, "epoch": None}
        if resume_ckpt is not None:
            self._restore(resume_ckpt)

    # -- setup helpers ---------------------------------------------------------------------------
    def batches_per_epoch(self) -> int:
        """Optimizer steps in one epoch on this rank (every rank takes the same count)."""
        per_rank = -(-len(self.train_data) // self.dist.world_size)
        batches = -(-per_rank // self.cfg.batch_size)
        return batches if self.cfg.max_steps_per_epoch is None else min(batches, self.cfg.max_steps_per_epoch)

    def _resume_checkpoint(self) -> dict[str, Any] | None:
        last = self.out_dir / ckpt_io.LAST
        if not last.is_file():
            raise StoreError(f"{self.out_dir}: nothing to resume (no {ckpt_io.LAST})")
        return ckpt_io.load_checkpoint(last)

    def _data_meta(self, ds: Any, store: Any) -> dict[str, Any]:
        templates = {s: torch.from_numpy(np.asarray(t, np.float32).reshape(-1)) for s, t in ds.templates.items() if s in self.train_subjects}
        return {
            "store_path": self.store_path if store.is_remote else str(Path(self.store_path).resolve()), "store_fingerprint": store.fingerprint,
            "dataset": ds.name, "dataset_fingerprint": ds.fingerprint, "kind": ds.kind, "native_fps": ds.fps, "fps": self.fps,
            "frame_stride": self.stride, "units": ds.units, "normalization_recipe": json.loads(json.dumps(ds.normalization, default=str)),
            "channel_names": ds.channel_names, "channel_groups": ds.channel_groups, "topology_id": ds.topology_id,
            "n_vertices": ds.n_vertices, "n_channels": ds.n_channels, "train_subjects": self.train_subjects,
            "unseen_subject": self.cfg.unseen_subject or self.train_subjects[0], "templates": templates,
            "regions": {k: torch.from_numpy(np.asarray(v, np.int64)) for k, v in ds.regions.items()},
            "faces": torch.from_numpy(np.asarray(ds.faces, np.int64)) if ds.faces is not None else None,
            "split": {"scheme": self.pipeline.split.scheme, "train": self.pipeline.split.train, "val": self.pipeline.split.val,
                      "test": self.pipeline.split.test, "hash": ds.split_info(self.pipeline.split.scheme).get("hash")},
            "feature_key": self.feature_key,
        }

    def _restore(self, ckpt: dict[str, Any]) -> None:
        try:
            self.model.load_checkpoint_state(ckpt["model"])
        except TrainingError as err:
            raise TrainingError(f"{self.out_dir / ckpt_io.LAST}: {err}") from None
        self.optimizer.load_state_dict(ckpt["optimizer"])
        self.start_epoch = int(ckpt["epoch"]) + 1
        self.global_step = int(ckpt["global_step"])
        self.best = dict(ckpt["best"])
        rng = ckpt["rng"]
        torch.set_rng_state(rng["torch"])
        self.generator.set_state(rng["generator"])
        if torch.cuda.is_available() and rng.get("cuda") is not None:
            torch.cuda.set_rng_state_all(list(rng["cuda"]))
        if ckpt["data"].get("store_fingerprint") != self.data_meta["store_fingerprint"]:
            self.reporter("warning", {"message": "the store changed since the checkpoint was written (fingerprint differs)"})
        if self.dist.is_main:
            ckpt_io.truncate_metrics(self.out_dir, int(ckpt["epoch"]))

    # -- steps -----------------------------------------------------------------------------------
    def _prepare(self, batch: dict[str, Any]) -> tuple[torch.Tensor, torch.Tensor | None, dict[str, Any]]:
        batch = _to(batch, self.device)
        template = batch["template"]
        x0 = self.model.to_model_space(batch["frames"], template)
        model_template = self.model.model_template(template, x0.shape[0], x0.device)
        if self.model_cfg.resolved_target == "absolute" and template is None:
            model_template = None
        return x0, model_template, batch

    def _forward(self, x_t: torch.Tensor, t: torch.Tensor, batch: dict[str, Any], template: torch.Tensor | None, *, training: bool = True) -> torch.Tensor:
        # validation bypasses the DDP wrapper: ranks may hold different numbers of validation batches,
        # and DDP's forward would wait on a collective the other ranks never join
        module = self.step_module if training else getattr(self.step_module, "module", self.step_module)
        if self.autocast_dtype is None:
            return module(x_t, t, batch, template)
        with torch.autocast(device_type="cuda", dtype=self.autocast_dtype):
            return module(x_t, t, batch, template).float()

    def train_step(self, batch: dict[str, Any]) -> float:
        if not torch.isfinite(batch["frames"]).all():
            raise TrainingError(f"{self.ds_name}: NaN/Inf frames in {', '.join(_bad_items(batch))}; fix the data (fdtools validate) before training")
        x0, template, batch = self._prepare(batch)
        b = x0.shape[0]
        t = torch.randint(0, self.scheduler.num_train_timesteps, (b,), generator=self.generator)
        noise = torch.randn(x0.shape, generator=self.generator).to(self.device)
        x_t = self.scheduler.add_noise(x0, noise, t.to(self.device))
        pred = self._forward(x_t, t.to(self.device), batch, template)
        target = x0 if self.scheduler.prediction_type == "sample" else (noise if self.scheduler.prediction_type == "epsilon" else self.scheduler.get_velocity(x0, noise, t))
        loss = masked_loss(pred, target, batch.get("loss_mask", batch["mask"]), self.cfg.loss, self.cfg.huber_delta)
        if not torch.isfinite(loss.detach()):
            raise TrainingError(f"non-finite training loss ({float(loss.detach())}) at step {self.global_step} on {', '.join(batch['names'][:5])};"
                                " lower train.lr, set train.grad_clip or check the data")
        set_lr(self.optimizer, scheduled_lr(self.cfg, self.global_step, self.total_steps))
        optimizer_step(self.optimizer, self.scaler, loss, self.model.parameters(), self.cfg.grad_clip)
        self.global_step += 1
        return float(loss.detach())

    @torch.no_grad()
    def validate(self) -> float | None:
        """Mean loss over the validation windows at fixed timesteps with fixed per-item noise."""
        if not self.val_members:
            return None
        self.model.eval()
        n_t = self.cfg.val_timesteps
        steps = np.unique(np.round(np.linspace(0, self.scheduler.num_train_timesteps - 1, n_t + 2)[1:-1]).astype(np.int64)) if n_t > 1 else np.array([self.scheduler.num_train_timesteps // 2])
        mine = list(range(self.dist.rank, len(self.val_data), self.dist.world_size))
        total = torch.zeros(2, dtype=torch.float64)
        for start in range(0, len(mine), self.cfg.batch_size):
            idx = mine[start:start + self.cfg.batch_size]
            x0, template, batch = self._prepare(collate([self.val_data[i] for i in idx]))
            for ts in steps:
                noise = torch.stack([torch.randn(x0.shape[1:], generator=torch.Generator().manual_seed(self.cfg.seed * 100003 + i * 131 + int(ts))) for i in idx]).to(self.device)
                t = torch.full((len(idx),), int(ts), dtype=torch.long, device=self.device)
                x_t = self.scheduler.add_noise(x0, noise, t)
                all_conditions = self.model_cfg.uses_style and self.cfg.val_unseen_conditions == "all"
                for subject, weights in validation_conditions(batch["subject"], batch["seen"], len(self.train_subjects), all_conditions):
                    pred = self._forward(x_t, t, {**batch, "subject": subject}, template, training=False)
                    for j in range(len(idx)):
                        if weights[j] > 0:
                            total[0] += weights[j] * float(masked_loss(pred[j:j + 1], x0[j:j + 1], batch.get("loss_mask", batch["mask"])[j:j + 1], self.cfg.loss, self.cfg.huber_delta))
                            total[1] += weights[j]
        total = all_reduce_sum(total, self.dist)
        self.model.train()
        return float(total[0] / total[1]) if total[1] > 0 else None

    # -- checkpoints -----------------------------------------------------------------------------
    def checkpoint_payload(self, epoch: int) -> dict[str, Any]:
        from fdtools._version import __version__

        encoder = self.model.audio_encoder
        return {
            "format": ckpt_io.CHECKPOINT_FORMAT, "version": ckpt_io.CHECKPOINT_VERSION, "fdtools_version": __version__,
            "epoch": epoch, "global_step": self.global_step, "best": dict(self.best),
            "pipeline": self.pipeline.to_dict(), "model_config": self.model_cfg.to_dict(), "scheduler": self.scheduler.config,
            "encoder": {"spec": self.pipeline.audio.encoder, "options": dict(self.pipeline.audio.options), "signature": encoder.signature()},
            "data": self.data_meta, "model": self.model.checkpoint_state(), "optimizer": self.optimizer.state_dict(),
            "rng": {"torch": torch.get_rng_state(), "generator": self.generator.get_state(),
                    "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None},
        }

    # -- the loop --------------------------------------------------------------------------------
    def fit(self) -> dict[str, Any]:
        cfg = self.cfg
        if self.dist.is_main:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            ckpt_io.atomic_write_text(self.out_dir / ckpt_io.PIPELINE, json.dumps(self.pipeline.to_dict(), indent=2) + "\n")
        self.model.train()
        board = tensorboard_writer(self.out_dir) if cfg.tensorboard and self.dist.is_main else None
        try:
            return self._epochs(board)
        finally:
            if board is not None:
                board.close()

    def _epochs(self, board: Any) -> dict[str, Any]:
        cfg = self.cfg
        last_record: dict[str, Any] = {}
        for epoch in range(self.start_epoch, cfg.epochs):
            started = time.perf_counter()
            self.train_data.set_epoch(epoch)
            order = epoch_indices(len(self.train_data), seed=cfg.seed, epoch=epoch, rank=self.dist.rank, world_size=self.dist.world_size)
            loader = torch.utils.data.DataLoader(torch.utils.data.Subset(self.train_data, order), batch_size=cfg.batch_size, shuffle=False,
                                                 collate_fn=collate, num_workers=cfg.num_workers, pin_memory=self.device.type == "cuda")
            n_batches = self.batches_per_epoch()
            self.reporter("epoch_start", {"epoch": epoch, "epochs": cfg.epochs, "batches": n_batches})
            losses = []
            for i, batch in enumerate(loader):
                if i >= n_batches:
                    break
                losses.append(self.train_step(batch))
                self.reporter("step", {"epoch": epoch, "step": self.global_step, "loss": losses[-1]})
            train_sum = all_reduce_sum(torch.tensor([sum(losses), len(losses)], dtype=torch.float64), self.dist)
            train_loss = float(train_sum[0] / max(train_sum[1], 1))
            val_loss = self.validate()
            if val_loss is not None and not math.isfinite(val_loss):
                raise TrainingError(f"non-finite validation loss ({val_loss}) after epoch {epoch}; lower train.lr or check the data")
            metric = val_loss if self.val_members else train_loss
            improved = self.best["value"] is None or (metric is not None and math.isfinite(metric) and metric < self.best["value"])
            if improved:
                self.best = {"metric": self.best["metric"], "value": metric, "epoch": epoch}
            last_record = {"epoch": epoch, "step": self.global_step, "train_loss": train_loss, "val_loss": val_loss,
                           "lr": self.optimizer.param_groups[0]["lr"], "seconds": round(time.perf_counter() - started, 3), "best": improved}
            if self.dist.is_main:
                payload = self.checkpoint_payload(epoch)
                ckpt_io.atomic_torch_save(payload, self.out_dir / ckpt_io.LAST)
                if improved:
                    ckpt_io.atomic_torch_save(payload, self.out_dir / ckpt_io.BEST)
                ckpt_io.append_metrics(self.out_dir, last_record)
                if board is not None:
                    for name, value in (("loss/train", train_loss), ("loss/val", val_loss), ("lr", last_record["lr"])):
                        if value is not None:
                            board.add_scalar(name, value, self.global_step)
                    board.flush()
                log.info("epoch %d/%d: train loss %.5f, val loss %s%s (%.1f s)", epoch + 1, cfg.epochs, train_loss,
                         "n/a" if val_loss is None else f"{val_loss:.5f}", " (best)" if improved else "", last_record["seconds"])
            barrier(self.dist)
            self.reporter("epoch_end", last_record)
        return {"run": str(self.out_dir), "epochs": cfg.epochs, "global_step": self.global_step, "best": self.best,
                "last": last_record, "dataset": self.ds_name, "world_size": self.dist.world_size,
                "feature_key": self.feature_key, "device": str(self.device)}


def train(pipeline: Pipeline, store_path: str | Path, out_dir: str | Path, *, dataset: str | None = None, resume: bool = False,
          reporter: Reporter | None = None, init: str | Path | None = None) -> dict[str, Any]:
    """Train (or resume) a run; returns a summary dict. Joins/leaves torch.distributed when launched by torchrun."""
    if pipeline.is_joint:  # several datasets, one trunk: fdtools.train.joint
        from fdtools.train.joint import train_joint

        if dataset is not None:
            raise ConfigError(f"pipeline {pipeline.name} names its datasets per head; --dataset applies to single-dataset pipelines")
        return train_joint(pipeline, store_path, out_dir, resume=resume, reporter=reporter, init=init)
    info = init_distributed(pipeline.train.device)
    try:
        trainer = Trainer(pipeline, store_path, out_dir, dataset=dataset, resume=resume, reporter=reporter, dist_info=info)
        if init is not None and not resume:  # --init RUN: the trunk starts from a trained (joint) run
            from fdtools.train.init_from import init_trunk

            trainer.reporter("init", init_trunk(trainer.model, init))
        return trainer.fit()
    finally:
        shutdown(info)
