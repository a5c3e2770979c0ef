"""The contract every source-format reader implements.

A reader turns one source tree, in the layout its owners released, into (the records are defined
in :mod:`fdtools.records`, below the store, and re-exported here):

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
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

# the records a reader returns, defined below the store so that the store writer can take them too
from fdtools.records import DatasetDescription, Kind, RegionSet, SourceSequence

__all__ = ["DatasetDescription", "FormatOption", "FormatReader", "Kind", "RegionSet", "SourceItem", "SourceSequence",
           "check_finite", "sha256_file", "sha256_files"]


@dataclass
class FormatOption:
    """A format-specific ingest option; becomes ``--<name>`` on ``fdtools ingest <format>``."""

    name: str  # python identifier; the CLI flag is name with '_' -> '-'
    type: type  # str, int, float, bool or Path
    default: Any
    help: str
    choices: tuple[str, ...] | None = None
    bounds: tuple[float, float] | None = None  # valid range of a numeric option, checked at the command line


@dataclass(frozen=True)
class SourceItem:
    """One sequence to load: its store name, subject and source paths (relative to the root)."""

    name: str
    subject: str
    paths: tuple[str, ...]
    info: tuple[tuple[str, Any], ...] = ()  # reader-private hints, hashable

    def hint(self, key: str, default: Any = None) -> Any:
        return dict(self.info).get(key, default)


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
        # files of the tree a user gave that do not make it whole into the store, with why (see `report`)
        self.reported: dict[str, str] = {}

    def report(self, path: str | Path, problem: str) -> None:
        """Note that ``path`` (a file the user gave) is not read, or not wholly, and why. Ingest warns
        about each noted file by name, and ``--strict`` makes it an error: nothing vanishes silently."""
        self.reported.setdefault(str(path), problem)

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
