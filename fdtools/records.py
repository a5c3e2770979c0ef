"""The in-memory records of a dataset and of one sequence, before they are written to a store.

Source-format readers produce them (:mod:`fdtools.formats.base` is their contract), and so do the
sampler, the retargeter and the blendshape basis; the store writer (:mod:`fdtools.store.writer`) takes
them. They live here, below both, so that the store never imports the readers. :func:`file_stem` is the
file name of a sequence, which exports write and the mesh-sequence reader reads back.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

Kind = Literal["vertex", "rig"]


@dataclass
class RegionSet:
    """A named set of vertex indices (``lips``, ``upper_face``, ...) with where it came from."""

    indices: np.ndarray  # int64, sorted, unique, 0-based
    source: str = ""
    threshold: float | None = None  # for soft masks: weight > threshold was kept


@dataclass
class DatasetDescription:
    """Dataset-level metadata a reader knows before loading any sequence."""

    kind: Kind
    fps: float  # nominal native fps; each sequence also records its own
    units: str  # raw units of the frames: "m", "mm", "unitless", "rig units", "unknown"
    source_format: str  # registry name of the reader, e.g. "biwi"
    coordinates: str = ""  # axis convention in words, e.g. "y up, z towards the viewer"
    normalization: dict[str, Any] = field(default_factory=lambda: {"recipe": "none"})
    # vertex datasets
    n_vertices: int | None = None
    faces: np.ndarray | None = None  # (F, 3) int, 0-based
    topology_id: str | None = None  # e.g. "biwi_23370", "flame_5023", "meshtalk_6172"
    templates: dict[str, np.ndarray] = field(default_factory=dict)  # subject -> (V, 3) float32
    regions: dict[str, RegionSet] = field(default_factory=dict)
    # rig datasets
    channel_names: list[str] | None = None  # (C,) canonical names, e.g. ARKit camelCase
    channel_groups: dict[str, list[str]] = field(default_factory=dict)  # "mouth", "upper_face", ...
    channel_ranges: dict[str, tuple[float, float]] | None = None
    # anything else worth keeping (annotation type, original layout, ...)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def n_channels(self) -> int:
        if self.kind == "vertex":
            assert self.n_vertices is not None
            return 3 * self.n_vertices
        assert self.channel_names is not None
        return len(self.channel_names)


@dataclass
class SourceSequence:
    """One loaded sequence, before alignment. ``frames`` is (T, C) float32, C = 3V for vertex data."""

    name: str
    subject: str
    frames: np.ndarray
    fps: float
    source_file: str  # main source file, relative to the root, posix separators
    source_sha256: str
    sentence: str | None = None
    audio: np.ndarray | None = None  # mono float32 at 16 kHz, or None when the source has none
    audio_source_rate: int | None = None  # sample rate of the source audio file
    audio_file: str | None = None
    labels: dict[str, Any] = field(default_factory=dict)  # emotion, language, take, ...
    timestamps: np.ndarray | None = None  # (T,) seconds from the source (BEAT time, LLF timecode, ...)
    notes: dict[str, Any] = field(default_factory=dict)  # gaps, source frame ids, warnings
    valid: np.ndarray | None = None  # (T,) bool: False where the reader filled a frame; None = all real


_UNSAFE_IN_FILE_NAMES = re.compile(r"[^A-Za-z0-9._@-]+")


def file_stem(name: str) -> str:
    """A sequence name made safe as a file name (``F1_e01``, ``2_scott_0_1_1@0:30`` -> ``..._0_30``)."""
    stem = _UNSAFE_IN_FILE_NAMES.sub("_", name).strip("._") or "sequence"
    return stem
