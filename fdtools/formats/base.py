"""The contract every source-format reader implements.

A reader turns one source tree, in the layout its owners released, into

* one :class:`DatasetDescription` (kind, fps, units, channel names or topology, templates, regions),
  built once in the main process by :meth:`FormatReader.describe`;
* an ordered list of lightweight, picklable :class:`SourceItem` descriptors (:meth:`FormatReader.items`);
* one :class:`SourceSequence` per item (:meth:`FormatReader.load`), called in worker processes, so a
  reader instance must be picklable and must not hold open files.

Readers never trim audio against frames: the ingest layer applies one documented alignment rule
(:func:`fdtools.ingest.align_audio_and_frames`) to every format. Readers raise
:class:`fdtools.errors.FormatError` naming the file for any bad input.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np

Kind = Literal["vertex", "rig"]


@dataclass
class RegionSet:
    """A named set of vertex indices (``lips``, ``upper_face``, ...) with where it came from."""

    indices: np.ndarray  # int64, sorted, unique, 0-based
    source: str = ""
    threshold: float | None = None  # for soft masks: weight > threshold was kept


@dataclass
class FormatOption:
    """A format-specific ingest option; becomes ``--<name>`` on ``fdtools ingest <format>``."""

    name: str  # python identifier; the CLI flag is name with '_' -> '-'
    type: type  # str, int, float, bool or Path
    default: Any
    help: str
    choices: tuple[str, ...] | None = None
    bounds: tuple[float, float] | None = None  # valid range of a numeric option, checked at the command line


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


@dataclass(frozen=True)
class SourceItem:
    """One sequence to load: its store name, subject and source paths (relative to the root)."""

    name: str
    subject: str
    paths: tuple[str, ...]
    info: tuple[tuple[str, Any], ...] = ()  # reader-private hints, hashable

    def hint(self, key: str, default: Any = None) -> Any:
        return dict(self.info).get(key, default)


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


class FormatReader:
    """Base class of the source-format readers (see the module docstring for the contract)."""

    name: ClassVar[str]
    kind: ClassVar[Kind]
    description: ClassVar[str]  # one line, shown by `fdtools ingest --help`
    options: ClassVar[tuple[FormatOption, ...]] = ()

    def __init__(self, root: str | Path, **options: Any) -> None:
        self.root = Path(root)
        known = {o.name: o.default for o in self.options}
        unknown = set(options) - set(known)
        if unknown:
            raise TypeError(f"{self.name}: unknown option(s) {sorted(unknown)}")
        known.update(options)
        self.opts: dict[str, Any] = known

    @classmethod
    def detect(cls, root: Path) -> bool:
        """Return True when ``root`` looks like a tree of this format."""
        return False

    def describe(self) -> DatasetDescription:
        raise NotImplementedError

    def items(self) -> list[SourceItem]:
        """Every sequence in the tree, in a deterministic order (sorted by name)."""
        raise NotImplementedError

    def load(self, item: SourceItem) -> SourceSequence:
        raise NotImplementedError


def sha256_file(path: str | Path, chunk_size: int = 1 << 20) -> str:
    """Hex sha256 of a file, read in chunks (constant memory)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk_size):
            digest.update(block)
    return digest.hexdigest()


def sha256_files(paths: list[str | Path]) -> str:
    """One sha256 over several files in the given order (e.g. the .vl frames of one sequence)."""
    digest = hashlib.sha256()
    for path in paths:
        with open(path, "rb") as fh:
            while block := fh.read(1 << 20):
                digest.update(block)
    return digest.hexdigest()


def check_finite(path: str | Path, array: np.ndarray, what: str = "values") -> None:
    """Raise FormatError naming ``path`` when ``array`` holds NaN or Inf."""
    from fdtools.errors import FormatError

    if not np.isfinite(array).all():
        bad = int((~np.isfinite(array)).sum())
        raise FormatError(path, f"{bad} NaN/Inf {what}")
