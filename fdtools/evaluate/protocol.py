"""Which ground-truth members an evaluation scores and under which subject conditions.

* **Test-A**: test members whose subject is a training subject, each conditioned on itself.
* **Test-B**: test members of subjects unseen in training, each sampled under *every* training
  subject's condition with its own (the test subject's) template; metrics are averaged over the
  conditions (:func:`fdtools.metrics.mean_over_replicates`) and the paper's Diversity is taken
  across them.

The split comes from the run's split scheme: ``--split NAME``, else ``test_a`` / ``test_b`` when the
scheme has them (the BIWI protocol), else the run's own test split.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterator

import numpy as np

from fdtools.errors import ConfigError, SplitError
from fdtools.splits.members import member_frame_range, member_sample_range, parse_member
from fdtools.train.data import frame_stride, resolve_split

PROTOCOLS = ("test-a", "test-b")


@dataclass
class ProtocolSelection:
    protocol: str
    scheme: str
    split: str
    members: list[str]
    conditions: dict[str, list[str]]  # member -> conditions to sample / score
    skipped: list[dict[str, str]] = field(default_factory=list)

    @property
    def sampler_conditions(self) -> str:
        return "own" if self.protocol == "test-a" else "all"


def select_members(ds: Any, scheme: str, split: str | None, protocol: str, train_subjects: list[str], default_split: str) -> ProtocolSelection:
    if protocol not in PROTOCOLS:
        raise ConfigError(f"unknown protocol {protocol!r} (choose from {', '.join(PROTOCOLS)})")
    if split is None:
        wanted = protocol.replace("-", "_")
        split = wanted if wanted in ds.splits.get(scheme, {}) else default_split
    members = list(dict.fromkeys(resolve_split(ds, scheme, split)))
    seen = set(train_subjects)
    chosen, skipped, conditions = [], [], {}
    for member in members:
        subject = ds.row(parse_member(member).name)["subject"]
        if (subject in seen) == (protocol == "test-a"):
            chosen.append(member)
            conditions[member] = [subject] if protocol == "test-a" else list(train_subjects)
        else:
            skipped.append({"member": member, "subject": subject,
                            "reason": "unseen subject (scored by test-b)" if protocol == "test-a" else "training subject (scored by test-a)"})
    if not chosen:
        what = "training subjects" if protocol == "test-a" else "subjects unseen in training"
        raise SplitError(f"{ds.name}: split {scheme}/{split} has no member of {what} for protocol {protocol} "
                         f"({len(members)} members, training subjects {', '.join(train_subjects)})")
    return ProtocolSelection(protocol, scheme, split, chosen, conditions, skipped)


@dataclass
class GroundTruth:
    """One member's ground truth at the run's frame rate, with its audio and template."""

    member: str
    sequence: str
    subject: str
    sentence: str | None
    frames: np.ndarray  # (T, C) at the run's fps
    audio: np.ndarray
    template: np.ndarray | None


def gt_stride(gt_fps: float, pred_fps: float) -> int:
    try:
        return frame_stride(gt_fps, pred_fps)
    except ConfigError:
        raise ConfigError(f"predictions at {pred_fps:g} fps cannot be compared with ground truth at {gt_fps:g} fps "
                          "(the ground-truth rate must be an integer multiple)") from None


def load_ground_truth(ds: Any, member: str, stride: int) -> GroundTruth:
    m = parse_member(member)
    seq = ds.sequence(m.name)
    f0, f1 = member_frame_range(m, seq.fps, seq.n_frames)
    a0, a1 = member_sample_range(m, seq.fps, seq.n_frames, seq.n_samples)
    return GroundTruth(member, m.name, seq.subject, seq.sentence, seq.read_frames(f0, f1)[::stride], seq.read_audio(a0, a1), seq.template)


def iter_ground_truth(ds: Any, members: list[str], stride: int) -> Iterator[GroundTruth]:
    for member in members:
        yield load_ground_truth(ds, member, stride)


def training_mean(ds: Any, members: list[str]) -> np.ndarray:
    """Mean frame (C,) over the training members (float64), minus each subject's template for vertex data.

    Vertex: the training mean *displacement*; rig: the training mean pose. Streams member by member.
    """
    total, count = np.zeros(ds.n_channels), 0
    for member in dict.fromkeys(members):
        m = parse_member(member)
        seq = ds.sequence(m.name)
        f0, f1 = member_frame_range(m, seq.fps, seq.n_frames)
        offset = seq.template.reshape(1, -1).astype(np.float64) if ds.kind == "vertex" else 0.0
        rows = max(1, (16 << 20) // (8 * ds.n_channels))
        for start in range(f0, f1, rows):
            frames = seq.read_frames(start, min(f1, start + rows)).astype(np.float64) - offset
            total += frames.sum(axis=0)
            count += len(frames)
    if not count:
        raise SplitError(f"{ds.name}: the training split has no frames")
    return total / count


def mismatched_audio(audio: np.ndarray, n_samples: int) -> np.ndarray:
    """Another clip's audio cut or repeated to ``n_samples`` (the length of the audio it replaces)."""
    audio = np.asarray(audio, np.float32).reshape(-1)
    if audio.size == 0:
        raise ConfigError("the replacement audio is empty")
    return np.resize(audio, n_samples).astype(np.float32)  # np.resize repeats the clip when it is shorter
