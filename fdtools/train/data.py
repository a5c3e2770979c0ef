"""Training data: random windows of store sequences, padded into batches with masks.

``WindowDataset`` reads one window per item straight from the store (only the chunks it needs), so
memory stays constant in the dataset size. The store is opened lazily in each process (first
``__getitem__``), never shared across a fork. Audio comes either as cached front-end features aligned
to the motion frames (``feature_key``) or as the raw 16 kHz samples under the window.

Split members are sequence names or windows of them, ``NAME@START:STOP`` in seconds
(:mod:`fdtools.splits`).
Windows are drawn from ``numpy.random.default_rng([seed, epoch, index])``, so an epoch is the same
whatever the number of workers or ranks, and a resumed run sees the same windows.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from fdtools.audio.align import ENCODER_HOP, ENCODER_RECEPTIVE_FIELD, align_features, aligned_frame_count, encoder_frame_count, frames_per_motion_frame
from fdtools.errors import ConfigError, SplitError
from fdtools.splits import member_frame_range, parse_member

SAMPLE_RATE = 16_000


def frame_stride(native_fps: float, motion_fps: float | None) -> int:
    """Integer decimation from the stored fps to the training fps (ConfigError when it does not divide)."""
    if motion_fps is None or abs(motion_fps - native_fps) < 1e-6:
        return 1
    ratio = native_fps / motion_fps
    if ratio < 1 or abs(ratio - round(ratio)) > 1e-6:
        raise ConfigError(f"train.motion_fps {motion_fps} must divide the dataset fps {native_fps}")
    return int(round(ratio))


@dataclass
class DataSpec:
    """Everything a worker needs to read items; picklable (no open store)."""

    store_path: str
    dataset: str
    members: list[str]
    subject_index: dict[str, int]
    fallback_subject: int
    stride: int = 1
    window_frames: int | None = None
    feature_key: str | None = None
    seed: int = 0
    fixed_windows: bool = False  # validation: the first window, no randomness
    max_frames: int | None = None  # cap on fixed windows
    # cached features for a contextual encoder head: the window's 50 Hz front-end frames, not aligned
    raw_cached_frames: bool = False


class WindowDataset(torch.utils.data.Dataset):
    """One (random) window per item (a split member, repeated per take length): frames, audio, template, subject."""

    def __init__(self, spec: DataSpec) -> None:
        self.spec = spec
        self.epoch = 0
        self._ds: Any = None
        self._features: Any = None

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.spec.members)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_ds"] = state["_features"] = None  # reopened in the worker
        return state

    def _dataset(self) -> Any:
        if self._ds is None:
            from fdtools.store import open_store

            self._ds = open_store(self.spec.store_path, mode="r")[self.spec.dataset]
            if self.spec.feature_key is not None:
                self._features = self._ds.features(self.spec.feature_key)
        return self._ds

    def __getitem__(self, index: int) -> dict[str, Any]:
        ds = self._dataset()
        spec = self.spec
        member = parse_member(spec.members[index])
        name = member.name
        seq = ds.sequence(name)
        m_start, m_stop = member_frame_range(member, seq.fps, seq.n_frames)
        fps = seq.fps / spec.stride
        k = frames_per_motion_frame(fps)
        n_motion = (m_stop - m_start) // spec.stride
        a_start = int(round(m_start * SAMPLE_RATE / seq.fps))
        if self._features is not None:
            whole_take = torch.from_numpy(np.asarray(self._features.get(name), dtype=np.float32))
            c0 = int(round(m_start * 50.0 / seq.fps))  # member ranges start at the matching 50 Hz frame
            # a member that stops before the end of its take keeps only its own audio: the 30 fps
            # alignment stretches whatever it is given onto the member's frames (the reference
            # stretches a whole clip's audio, so whole takes keep all of theirs)
            c1 = None if m_stop >= seq.n_frames else int(round(m_stop * 50.0 / seq.fps))
            cached = whole_take[c0:c1]
            n_avail = aligned_frame_count(n_motion, cached.shape[0], fps)
        else:
            n_avail = aligned_frame_count(n_motion, encoder_frame_count(seq.n_samples - a_start + ENCODER_RECEPTIVE_FIELD - ENCODER_HOP), fps)
        if n_avail < 1:
            raise ConfigError(f"{spec.dataset}/{name}: no motion frames with audio")
        length = n_avail
        start = 0
        limit = spec.max_frames if spec.fixed_windows else spec.window_frames
        if limit is not None and n_avail > limit:
            length = limit
            if not spec.fixed_windows:
                rng = np.random.default_rng([spec.seed, self.epoch, index])
                start = int(rng.integers(0, n_avail - limit + 1))
        f0 = m_start + start * spec.stride
        frames = np.asarray(seq.read_frames(f0, f0 + length * spec.stride)[:: spec.stride], dtype=np.float32)
        length = min(length, len(frames))
        frames = frames[:length]
        item: dict[str, Any] = {"frames": torch.from_numpy(frames), "length": length, "name": spec.members[index]}
        if seq.dataset.has_filled_frames:  # frames ingest filled (tracking loss, gaps) are left out of the loss
            item["valid"] = torch.from_numpy(seq.read_valid(f0, f0 + length * spec.stride)[:: spec.stride][:length].astype(bool))
        s0 = int(round(f0 * SAMPLE_RATE / seq.fps))
        # one receptive field of extra context so the encoder yields k frames for every motion frame
        s1 = int(round((f0 + length * spec.stride) * SAMPLE_RATE / seq.fps)) + ENCODER_RECEPTIVE_FIELD - ENCODER_HOP
        if self._features is not None and spec.raw_cached_frames:
            # the encoder frames the raw-audio path would compute for [s0, s1), read from the whole-take cache
            e0 = int(round(s0 / ENCODER_HOP))
            item["audio_features"] = whole_take[e0:e0 + encoder_frame_count(s1 - s0)]
        elif self._features is not None:
            aligned = align_features(cached, n_motion, fps)[start:start + length]
            item["audio_features"] = aligned.reshape(length * k, -1)
        else:
            audio = np.asarray(seq.read_audio(s0, s1), dtype=np.float32)
            item["audio"] = torch.from_numpy(np.pad(audio, (0, max(0, s1 - s0 - len(audio)))))
        template = seq.template
        item["template"] = torch.from_numpy(np.asarray(template, dtype=np.float32).reshape(-1)) if template is not None else None
        item["subject"] = spec.subject_index.get(seq.subject, spec.fallback_subject)
        item["seen"] = seq.subject in spec.subject_index  # unseen subjects are conditioned on the fallback
        item["fps"] = fps
        return item


def collate(items: list[dict[str, Any]]) -> dict[str, Any]:
    """Pad a list of items to the longest window; ``mask`` (B, T) marks real frames."""
    lengths = torch.tensor([it["length"] for it in items])
    t_max = int(lengths.max())
    batch: dict[str, Any] = {
        "frames": torch.stack([F.pad(it["frames"], (0, 0, 0, t_max - it["length"])) for it in items]),
        "mask": torch.arange(t_max)[None, :] < lengths[:, None],  # real (not padded) frames
        "lengths": lengths,
        "subject": torch.tensor([it["subject"] for it in items], dtype=torch.long),
        "seen": torch.tensor([it.get("seen", True) for it in items], dtype=torch.bool),
        "names": [it["name"] for it in items],
        "fps": items[0]["fps"],
    }
    if any("valid" in it for it in items):  # real frames that also hold source data: what the loss counts
        valid = torch.stack([F.pad(it.get("valid", torch.ones(it["length"], dtype=torch.bool)), (0, t_max - it["length"])) for it in items])
        batch["loss_mask"] = batch["mask"] & valid
    if items[0]["template"] is not None:
        batch["template"] = torch.stack([it["template"] for it in items])
    else:
        batch["template"] = None
    if "audio_features" in items[0]:
        batch["feature_lengths"] = [int(it["audio_features"].shape[0]) for it in items]
        n_max = max(batch["feature_lengths"])
        batch["audio_features"] = torch.stack([F.pad(it["audio_features"], (0, 0, 0, n_max - it["audio_features"].shape[0])) for it in items])
    else:
        s_max = max(it["audio"].shape[0] for it in items)
        batch["audio"] = torch.stack([F.pad(it["audio"], (0, s_max - it["audio"].shape[0])) for it in items])
    return batch


def windows_per_member(ds: Any, members: list[str], window_frames: int | None, stride: int, mode: str) -> list[str]:
    """Training items: each member repeated by how many windows its take holds (``mode="proportional"``).

    Repeats get distinct item indices and hence distinct random windows; ``mode="one"`` (or whole-
    sequence training) keeps one item per member.
    """
    if mode == "one" or window_frames is None:
        return list(members)
    items = []
    for member in members:
        parsed = parse_member(member)
        seq = ds.sequence(parsed.name)
        start, stop = member_frame_range(parsed, seq.fps, seq.n_frames)
        items.extend([member] * max(1, round((stop - start) / (window_frames * stride))))
    return items


def resolve_split(ds: Any, scheme: str, split_name: str) -> list[str]:
    """Members of ``ds.splits[scheme][split_name]``; SplitError naming what exists otherwise."""
    splits = ds.splits
    if scheme not in splits:
        raise SplitError(f"{ds.name}: no split scheme {scheme!r} (have: {', '.join(splits) or 'none'}); run `fdtools split STORE --scheme {scheme}`")
    if split_name not in splits[scheme]:
        raise SplitError(f"{ds.name}: split scheme {scheme!r} has no split {split_name!r} (have: {', '.join(splits[scheme])})")
    return list(splits[scheme][split_name])


def store_path_of(ds: Any) -> str:
    return str(Path(ds.store.path))
