"""Joint training: one trunk, one head per dataset, dataset-balanced mixed batches (``heads:`` pipelines).

Each head is resolved to an ordinary single-dataset pipeline (:mod:`fdtools.pipeline.heads`) and
gets what a single-dataset run gets: its split, training subjects, normalisation from its own training
split, windows and validation windows. What differs:

* every batch slot draws a head with probability ``weight`` (seeded per epoch) and the next item of
  that head's shuffled window list, so one batch may hold several datasets; an epoch has
  ceil(sum of the heads' window counts / batch_size) steps;
* items are padded to the longest window of the batch and masked per item; each head's items pass
  its noise encoder and output layer, the trunk runs once (:meth:`JointFaceDiffuser.forward_mixed`);
* the loss is the item-weighted mean of the heads' masked losses; the validation loss is the mean of
  the heads' validation losses (each also logged as ``val_loss_<head>``).

Checkpoints hold the joint pipeline and, per head, the single-dataset pipeline, model config and data
record a single-dataset checkpoint has, so ``load_run(RUN, head=NAME)`` returns an ordinary run.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from fdtools.audio.align import frames_per_motion_frame
from fdtools.audio.encoders import get_encoder
from fdtools.audio.features import ensure_features
from fdtools.diffusion import DDPMScheduler
from fdtools.errors import ConfigError, SplitError, StoreError
from fdtools.model.config import ModelConfig
from fdtools.model.joint import JointFaceDiffuser
from fdtools.pipeline import Pipeline
from fdtools.splits import member_name
from fdtools.train import checkpoint as ckpt_io
from fdtools.pipeline.train_config import TrainConfig
from fdtools.train.data import DataSpec, WindowDataset, collate, frame_stride, resolve_split, windows_per_member
from fdtools.pipeline.heads import head_weights
from fdtools.train.loop import (Reporter, Trainer, _autocast, _pick_dataset, _to, masked_loss, normalization_stats, optimizer_step,
                               scheduled_lr, set_lr)
from fdtools.train.subjects import order_training_subjects

JOINT_FORMAT = "joint"


def joint_model_config(pipe: Pipeline, ds: Any, n_subjects: int, audio_dim: int, fps: float, style: bool) -> ModelConfig:
    """A head's model config: its dataset's shape; auto noise encoders become x_t projections (conv_pool / linear)."""
    noise = pipe.model.noise_encoder
    if noise == "auto":
        noise = "conv_pool" if ds.kind == "vertex" else "linear"
    return replace(pipe.model, kind=ds.kind, n_channels=ds.n_channels, n_subjects=n_subjects, audio_dim=audio_dim,
                   audio_frames_per_frame=frames_per_motion_frame(fps), noise_encoder=noise, style="onehot" if style else "none",
                   diffusion_steps=int(pipe.diffusion["num_train_timesteps"]))


@dataclass
class HeadData:
    """One head's resolved data (field names are those :meth:`Trainer._data_meta` reads)."""

    name: str
    pipeline: Pipeline
    cfg: TrainConfig
    store_path: str
    dataset: str
    stride: int
    fps: float
    train_members: list[str]
    val_members: list[str]
    train_subjects: list[str]
    feature_key: str | None = None
    train_data: WindowDataset | None = None
    val_data: WindowDataset | None = None


class BalancedBatches(torch.utils.data.Sampler):
    """Batches of ``(head index, item index)``: each slot draws a head by weight, then that head's next item.

    Each head's items are walked in a seeded permutation (reshuffled when exhausted), so every window
    is seen about equally often; everything depends only on (seed, epoch).
    """

    def __init__(self, sizes: list[int], weights: list[float], batch_size: int, seed: int, steps: int | None = None) -> None:
        if len(sizes) != len(weights) or not sizes or min(sizes) < 1:
            raise ValueError("every head needs at least one item and a weight")
        self.sizes, self.batch_size, self.seed = list(sizes), int(batch_size), int(seed)
        total = float(sum(weights))
        self.weights = np.asarray(weights, np.float64) / total
        self.steps = steps if steps is not None else max(1, math.ceil(sum(sizes) / batch_size))
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return self.steps

    def __iter__(self):
        rng = np.random.default_rng([self.seed, self.epoch, 15])
        heads = rng.choice(len(self.sizes), size=self.steps * self.batch_size, p=self.weights)
        orders = [rng.permutation(n) for n in self.sizes]
        cursor = [0] * len(self.sizes)
        for b in range(self.steps):
            batch = []
            for h in heads[b * self.batch_size:(b + 1) * self.batch_size]:
                h = int(h)
                if cursor[h] == len(orders[h]):
                    orders[h], cursor[h] = rng.permutation(self.sizes[h]), 0
                batch.append((h, int(orders[h][cursor[h]])))
                cursor[h] += 1
            yield batch


class JointWindows(torch.utils.data.Dataset):
    """Items of several heads' window datasets, addressed as ``(head index, item index)``."""

    def __init__(self, names: list[str], datasets: list[WindowDataset]) -> None:
        self.names, self.datasets = names, datasets

    def set_epoch(self, epoch: int) -> None:
        for ds in self.datasets:
            ds.set_epoch(epoch)

    def __getitem__(self, index: tuple[int, int]) -> dict[str, Any]:
        h, i = index
        return {**self.datasets[h][i], "head": self.names[h]}


def collate_mixed(items: list[dict[str, Any]]) -> dict[str, Any]:
    """A mixed batch: per head ``groups[name]`` (its items collated, padded, with their batch ``index``),
    plus the batch-wide ``mask (B, T)``; items keep their order."""
    lengths = torch.tensor([it["length"] for it in items])
    t_max = int(lengths.max())
    groups: dict[str, dict[str, Any]] = {}
    for name in dict.fromkeys(it["head"] for it in items):
        index = [i for i, it in enumerate(items) if it["head"] == name]
        group = collate([items[i] for i in index])
        group["frames"] = F.pad(group["frames"], (0, 0, 0, t_max - group["frames"].shape[1]))
        group["mask"] = torch.arange(t_max)[None, :] < group["lengths"][:, None]
        group["index"] = torch.tensor(index, dtype=torch.long)
        groups[name] = group
    return {"groups": groups, "mask": torch.arange(t_max)[None, :] < lengths[:, None], "lengths": lengths,
            "heads": [it["head"] for it in items], "names": [it["name"] for it in items]}


class JointTrainer:
    """Trains a :class:`JointFaceDiffuser` on the heads of a joint pipeline; ``fit()`` as :class:`Trainer`."""

    def __init__(self, pipeline: Pipeline, store_path: str | Path, out_dir: str | Path, *, resume: bool = False,
                 reporter: Reporter | None = None) -> None:
        from fdtools.store import open_store
        from fdtools.train.distributed import init_distributed

        if not pipeline.is_joint:
            raise ConfigError(f"pipeline {pipeline.name} has no heads")
        self.pipeline, self.cfg = pipeline, pipeline.train
        self.store_path, self.out_dir = str(store_path), Path(out_dir)
        self.reporter = reporter or (lambda event, data: None)
        self.dist = init_distributed(self.cfg.device)
        if self.dist.enabled:
            raise ConfigError("joint training runs in one process; launch it without torchrun")
        self.device = self.dist.device
        resume_ckpt = None
        if resume:
            last = self.out_dir / ckpt_io.LAST
            if not last.is_file():
                raise StoreError(f"{self.out_dir}: nothing to resume (no {ckpt_io.LAST})")
            resume_ckpt = ckpt_io.load_checkpoint(last)
            if JOINT_FORMAT not in resume_ckpt:
                raise ConfigError(f"{last}: not a joint run; resume it with its own single-dataset pipeline")
        self.weights = head_weights(pipeline.to_dict())
        torch.manual_seed(self.cfg.seed)
        encoder = get_encoder(pipeline.audio.encoder, **pipeline.audio.options)
        store = open_store(self.store_path, mode="r")
        heads: dict[str, HeadData] = {}
        for name in pipeline.heads or {}:
            pipe = pipeline.head_pipeline(name)
            ds = _pick_dataset(store, pipe.dataset)
            stride = frame_stride(ds.fps, pipe.train.motion_fps)
            split = pipe.split
            train_members = resolve_split(ds, split.scheme, split.train)
            if not train_members:
                raise SplitError(f"{ds.name}: split {split.scheme}/{split.train} is empty")
            subjects = order_training_subjects(sorted({ds.row(member_name(m))["subject"] for m in train_members}),
                                               ds.split_info(split.scheme), pipe.train.subject_order,
                                               lambda message: self.reporter("warning", {"message": message}))
            if pipe.train.unseen_subject is not None and pipe.train.unseen_subject not in subjects:
                raise ConfigError(f"head {name}: train.unseen_subject {pipe.train.unseen_subject!r} is not a training subject ({', '.join(subjects)})")
            feature_key = None
            if encoder.cacheable and pipeline.audio.cache:
                feature_key = ensure_features(self.store_path, ds.name, encoder, on_sequence=lambda n: self.reporter("feature", {"name": n}))
            heads[name] = HeadData(name=name, pipeline=pipe, cfg=pipe.train, store_path=self.store_path, dataset=ds.name, stride=stride,
                                   fps=ds.fps / stride, train_members=train_members,
                                   val_members=resolve_split(ds, split.scheme, split.val) if split.val else [],
                                   train_subjects=subjects, feature_key=feature_key)
        self.heads = heads
        store = open_store(self.store_path, mode="r")  # reopened: feature caches may have been written
        n_union = sum(len(h.train_subjects) for h in heads.values())
        style = {"auto": n_union > 1, "onehot": True, "none": False}[pipeline.model.style]
        if resume_ckpt is not None:
            configs = {n: ModelConfig.from_dict(resume_ckpt[JOINT_FORMAT]["heads"][n]["model_config"]) for n in heads}
            style = bool(resume_ckpt[JOINT_FORMAT]["style"])
        else:
            configs = {n: joint_model_config(h.pipeline, store[h.dataset], len(h.train_subjects), encoder.dim, h.fps, style)
                       for n, h in heads.items()}
        self.model_configs = configs
        self.style = style
        self.model = JointFaceDiffuser(configs, encoder, {n: h.train_subjects for n, h in heads.items()}, style=style).to(self.device)
        self.data_meta: dict[str, dict[str, Any]] = {}
        for name, h in heads.items():
            ds, cfg = store[h.dataset], configs[name]
            mean, std = normalization_stats(ds, cfg.resolved_target, cfg.normalize, cfg.std_floor, h.train_members)
            self.model.head(name).set_normalization(torch.from_numpy(mean), torch.from_numpy(std))
            self.data_meta[name] = Trainer._data_meta(h, ds, store)
            subject_index = {s: i for i, s in enumerate(h.train_subjects)}
            fallback = subject_index[h.cfg.unseen_subject or h.train_subjects[0]]
            common = dict(store_path=self.store_path, dataset=h.dataset, subject_index=subject_index, fallback_subject=fallback,
                          stride=h.stride, feature_key=h.feature_key, seed=self.cfg.seed)
            items = windows_per_member(ds, h.train_members, h.cfg.window_frames, h.stride, h.cfg.windows_per_take)
            h.train_data = WindowDataset(DataSpec(members=items, window_frames=h.cfg.window_frames, **common))
            h.val_data = WindowDataset(DataSpec(members=h.val_members, fixed_windows=True, max_frames=h.cfg.val_max_frames, **common))
        self.store_fingerprint = store.fingerprint
        self.scheduler = DDPMScheduler.from_config(pipeline.diffusion)
        self.optimizer = torch.optim.Adam([p for p in self.model.parameters() if p.requires_grad], lr=self.cfg.lr,
                                          weight_decay=self.cfg.weight_decay)
        self.autocast_dtype, self.scaler = _autocast(self.device, self.cfg.amp)
        self.generator = torch.Generator().manual_seed(self.cfg.seed * 1000)
        names = list(heads)
        self.train_data = JointWindows(names, [heads[n].train_data for n in names])
        self.batches = BalancedBatches([len(heads[n].train_data) for n in names], [self.weights[n] for n in names], self.cfg.batch_size,
                                       self.cfg.seed, self.cfg.max_steps_per_epoch)
        self.total_steps = self.cfg.epochs * len(self.batches)
        self.start_epoch, self.global_step = 0, 0
        has_val = any(h.val_members for h in heads.values())
        self.best: dict[str, Any] = {"metric": "val_loss" if has_val else "train_loss", "value": None, "epoch": None}
        if resume_ckpt is not None:
            self._restore(resume_ckpt)

    def _restore(self, ckpt: dict[str, Any]) -> None:
        self.model.load_checkpoint_state(ckpt["model"])
        self.optimizer.load_state_dict(ckpt["optimizer"])
        self.start_epoch, self.global_step, self.best = int(ckpt["epoch"]) + 1, int(ckpt["global_step"]), dict(ckpt["best"])
        torch.set_rng_state(ckpt["rng"]["torch"])
        self.generator.set_state(ckpt["rng"]["generator"])
        if ckpt["data"].get("store_fingerprint") != self.store_fingerprint:
            self.reporter("warning", {"message": "the store changed since the checkpoint was written (fingerprint differs)"})
        ckpt_io.truncate_metrics(self.out_dir, int(ckpt["epoch"]))

    # -- steps -----------------------------------------------------------------------------------
    def _autocast(self):
        if self.autocast_dtype is None:
            return torch.autocast(self.device.type, enabled=False)
        return torch.autocast(device_type="cuda", dtype=self.autocast_dtype)

    def _group_inputs(self, name: str, group: dict[str, Any]) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor]:
        """(model-space x0 (b, T, C), model-space template or None, per-frame audio (b, T_g, k*Da)) of one head's items."""
        head = self.model.head(name)
        group = _to(group, self.device)
        template = group["template"]
        x0 = head.to_model_space(group["frames"], template)
        model_template = head.model_template(template, x0.shape[0], x0.device)
        if head.config.resolved_target == "absolute" and template is None:
            model_template = None
        if "audio_features" in group:
            cond = head.encode_frozen(group["audio_features"])
        else:
            t_g = int(group["lengths"].max())
            cond = head.encode_audio(group["audio"], [t_g] * x0.shape[0], group["fps"])
        return x0, model_template, cond

    def _target(self, x0: torch.Tensor, noise: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        kind = self.scheduler.prediction_type
        return x0 if kind == "sample" else (noise if kind == "epsilon" else self.scheduler.get_velocity(x0, noise, t))

    def train_step(self, batch: dict[str, Any]) -> float:
        b, t_max = batch["mask"].shape
        t = torch.randint(0, self.scheduler.num_train_timesteps, (b,), generator=self.generator).to(self.device)
        union = torch.zeros(b, dtype=torch.long)
        cond = None
        groups, targets = [], {}
        for name, group in batch["groups"].items():
            x0, template, cond_g = self._group_inputs(name, group)
            idx = group["index"]
            noise = torch.randn(x0.shape, generator=self.generator).to(self.device)
            t_g = t[idx.to(self.device)]
            x_t = self.scheduler.add_noise(x0, noise, t_g)
            if cond is None:
                cond = torch.zeros(b, t_max, cond_g.shape[-1], device=self.device)
            cond[idx.to(self.device), :cond_g.shape[1]] = cond_g[:, :t_max]
            union[idx] = self.model.union_index(name, group["subject"])
            groups.append((name, idx, x_t, template))
            targets[name] = (self._target(x0, noise, t_g), group["mask"].to(self.device))
        with self._autocast():
            preds = self.model.forward_mixed(groups, t, cond, union.to(self.device))
        loss = sum(masked_loss(preds[n].float(), tgt, mask, self.cfg.loss, self.cfg.huber_delta) * (len(mask) / b)
                   for n, (tgt, mask) in targets.items())
        set_lr(self.optimizer, scheduled_lr(self.cfg, self.global_step, self.total_steps))
        optimizer_step(self.optimizer, self.scaler, loss, self.model.parameters(), self.cfg.grad_clip)
        self.global_step += 1
        return float(loss.detach())

    @torch.no_grad()
    def validate_head(self, name: str) -> float | None:
        """Mean loss over head ``name``'s validation windows at fixed timesteps with fixed per-item noise."""
        h = self.heads[name]
        if not h.val_members:
            return None
        head = self.model.head(name)
        n_t, n_train = self.cfg.val_timesteps, self.scheduler.num_train_timesteps
        steps = np.unique(np.round(np.linspace(0, n_train - 1, n_t + 2)[1:-1]).astype(np.int64)) if n_t > 1 else np.array([n_train // 2])
        total, count = 0.0, 0
        for start in range(0, len(h.val_data), self.cfg.batch_size):
            idx = list(range(start, min(len(h.val_data), start + self.cfg.batch_size)))
            group = collate([h.val_data[i] for i in idx])
            x0, template, cond = self._group_inputs(name, group)
            mask = group["mask"].to(self.device)
            for ts in steps:
                noise = torch.stack([torch.randn(x0.shape[1:], generator=torch.Generator().manual_seed(self.cfg.seed * 100003 + i * 131 + int(ts)))
                                     for i in idx]).to(self.device)
                t = torch.full((len(idx),), int(ts), dtype=torch.long, device=self.device)
                with self._autocast():
                    pred = head(self.scheduler.add_noise(x0, noise, t), t, cond, group["subject"].to(self.device), template).float()
                target = self._target(x0, noise, t)
                for j in range(len(idx)):
                    total += float(masked_loss(pred[j:j + 1], target[j:j + 1], mask[j:j + 1], self.cfg.loss, self.cfg.huber_delta))
                    count += 1
        return total / count if count else None

    # -- checkpoints -----------------------------------------------------------------------------
    def checkpoint_payload(self, epoch: int) -> dict[str, Any]:
        from fdtools._version import __version__

        encoder = self.model.audio_encoder
        return {
            "format": ckpt_io.CHECKPOINT_FORMAT, "version": ckpt_io.CHECKPOINT_VERSION, "fdtools_version": __version__,
            "epoch": epoch, "global_step": self.global_step, "best": dict(self.best),
            "pipeline": self.pipeline.to_dict(), "scheduler": self.scheduler.config,
            "encoder": {"spec": self.pipeline.audio.encoder, "options": dict(self.pipeline.audio.options), "signature": encoder.signature()},
            "data": {"store_path": str(Path(self.store_path).resolve()), "store_fingerprint": self.store_fingerprint,
                     "heads": list(self.heads)},
            JOINT_FORMAT: {
                "style": self.style, "weights": dict(self.weights),
                "union_subjects": [[d, s] for d, s in self.model.union_subjects],
                "heads": {n: {"model_config": self.model_configs[n].to_dict(), "data": self.data_meta[n],
                              "pipeline": self.heads[n].pipeline.to_dict()} for n in self.heads},
            },
            "model": self.model.checkpoint_state(), "optimizer": self.optimizer.state_dict(),
            "rng": {"torch": torch.get_rng_state(), "generator": self.generator.get_state(),
                    "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None},
        }

    # -- the loop --------------------------------------------------------------------------------
    def fit(self) -> dict[str, Any]:
        cfg = self.cfg
        self.out_dir.mkdir(parents=True, exist_ok=True)
        ckpt_io.atomic_write_text(self.out_dir / ckpt_io.PIPELINE, json.dumps(self.pipeline.to_dict(), indent=2) + "\n")
        self.model.train()
        last_record: dict[str, Any] = {}
        for epoch in range(self.start_epoch, cfg.epochs):
            started = time.perf_counter()
            self.train_data.set_epoch(epoch)
            self.batches.set_epoch(epoch)
            loader = torch.utils.data.DataLoader(self.train_data, batch_sampler=self.batches, collate_fn=collate_mixed,
                                                 num_workers=cfg.num_workers, pin_memory=self.device.type == "cuda")
            self.reporter("epoch_start", {"epoch": epoch, "epochs": cfg.epochs, "batches": len(self.batches)})
            losses = []
            for batch in loader:
                losses.append(self.train_step(batch))
                self.reporter("step", {"epoch": epoch, "step": self.global_step, "loss": losses[-1]})
            train_loss = float(np.mean(losses)) if losses else float("nan")
            self.model.eval()
            head_val = {n: self.validate_head(n) for n in self.heads}
            self.model.train()
            scored = [v for v in head_val.values() if v is not None]
            val_loss = float(np.mean(scored)) if scored else None
            metric = val_loss if self.best["metric"] == "val_loss" else train_loss
            improved = self.best["value"] is None or (metric is not None and math.isfinite(metric) and metric < self.best["value"])
            if improved:
                self.best = {"metric": self.best["metric"], "value": metric, "epoch": epoch}
            last_record = {"epoch": epoch, "step": self.global_step, "train_loss": train_loss, "val_loss": val_loss,
                           **{f"val_loss_{n}": v for n, v in head_val.items()},
                           "lr": self.optimizer.param_groups[0]["lr"], "seconds": round(time.perf_counter() - started, 3), "best": improved}
            payload = self.checkpoint_payload(epoch)
            ckpt_io.atomic_torch_save(payload, self.out_dir / ckpt_io.LAST)
            if improved:
                ckpt_io.atomic_torch_save(payload, self.out_dir / ckpt_io.BEST)
            ckpt_io.append_metrics(self.out_dir, last_record)
            self.reporter("epoch_end", last_record)
        return {"run": str(self.out_dir), "epochs": cfg.epochs, "global_step": self.global_step, "best": self.best,
                "last": last_record, "dataset": "+".join(h.dataset for h in self.heads.values()), "heads": list(self.heads),
                "world_size": 1, "feature_key": {n: h.feature_key for n, h in self.heads.items()}, "device": str(self.device)}


def train_joint(pipeline: Pipeline, store_path: str | Path, out_dir: str | Path, *, resume: bool = False,
                reporter: Reporter | None = None, init: str | Path | None = None) -> dict[str, Any]:
    """Train (or resume) a joint run; returns a summary dict like :func:`fdtools.train.loop.train`.

    ``init``: a run whose trunk the new heads start from (not applied when resuming)."""
    trainer = JointTrainer(pipeline, store_path, out_dir, resume=resume, reporter=reporter)
    if init is not None and not resume:
        from fdtools.train.init_from import init_trunk

        trainer.reporter("init", init_trunk(trainer.model, init))
    return trainer.fit()
