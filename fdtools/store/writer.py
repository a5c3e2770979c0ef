"""Streaming, atomic, resumable writing of one dataset into a store.

A dataset is written into a hidden sibling of the store, ``.<store>.<dataset>.partial/``, and only
moved into the store and listed in the root metadata by :meth:`DatasetWriter.commit`. Until then
readers and ``validate`` do not see it, and an existing store is never touched. The partial folder
keeps a journal, rewritten atomically at every checkpoint, of the sequences that are completely
written; re-running the same ingest resumes after the last checkpoint (anything written after it is
truncated away), and an ingest with different inputs restarts cleanly.

Memory is bounded by one frames chunk plus the sequence being added, whatever the dataset size.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import sys
import time
import uuid
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import zarr

from fdtools._version import __version__
from fdtools.errors import NonFiniteError, StoreError
from fdtools.finite import require_finite
from fdtools.records import DatasetDescription, SourceSequence
from fdtools.store import layout as L
from fdtools.store._json import read_json, to_jsonable, update_zarr_attrs, write_json_atomic
from fdtools.store._lock import WriterLock, metadata_lock
from fdtools.store.consolidate import refresh_consolidated
from fdtools.store._chunkfiles import ChunkFiles
from fdtools.store.checksums import ChunkDigests, rows_crc
from fdtools.store.stats import RunningStats, load_stats, save_stats

JOURNAL = "journal.json"
WRITE_CONCURRENCY = 64  # zarr's default of 10 concurrent chunk writes leaves the disk idle


def now_iso() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def partial_path(store: Path, dataset: str) -> Path:
    return store.parent / f".{store.name}.{dataset}.partial"


class _AppendBuffer:
    """Collects rows for a 1-D or 2-D zarr array and writes them in whole chunks.

    Only the ragged tail (less than one chunk) is ever copied into the buffer; the chunk-aligned
    middle of each appended block is written straight from the caller's array.
    """

    def __init__(self, array: zarr.Array, chunk_rows: int, written: int, digests: list[int] | None = None) -> None:
        self.array, self.chunk_rows, self.written = array, chunk_rows, written
        self.tail: np.ndarray | None = None
        self.raw = ChunkFiles.for_array(array)  # direct chunk-file writes when the layout allows
        # checksums of the completed chunks come from the journal; the chunk in progress is re-read
        complete = written // chunk_rows
        known = (digests or [])[:complete]
        if len(known) != complete:  # a journal without them: recompute, one chunk at a time
            known = [rows_crc(array[i * chunk_rows:(i + 1) * chunk_rows]) for i in range(complete)]
        partial = array[complete * chunk_rows:written] if written % chunk_rows else None
        self.checksums = ChunkDigests(chunk_rows, known, partial)

    def _write(self, rows: np.ndarray) -> None:
        try:
            self._write_rows(rows)
        except OSError as err:  # disk full (ENOSPC), file-size limit (EFBIG), I/O errors
            where = err.filename or (Path(str(self.array.store.root)) / self.array.path if hasattr(self.array.store, "root") else self.array.path)
            raise StoreError(f"{where}: cannot write ({err.strerror or err}); the partial dataset keeps its last checkpoint, "
                             "re-run the ingest after freeing space") from None

    def reserve(self, end: int) -> None:
        """Make the array at least ``end`` rows long (geometric growth: each resize rewrites the array metadata)."""
        if self.array.shape[0] < end:
            capacity = max(end, 2 * self.array.shape[0], 8 * self.chunk_rows)
            self.array.resize((capacity,) + self.array.shape[1:])

    def _write_rows(self, rows: np.ndarray) -> None:
        end = self.written + len(rows)
        self.reserve(end)
        if self.raw is not None:
            self.raw.write(self.written, rows)
        else:
            with zarr.config.set({"async.concurrency": WRITE_CONCURRENCY}):
                self.array[self.written:end] = rows
        self.checksums.update(np.asarray(rows, dtype=self.array.dtype))
        self.written = end

    def append(self, rows: np.ndarray) -> None:
        if not len(rows):
            return
        if self.tail is not None:  # complete the pending chunk first
            need = self.chunk_rows - (self.written % self.chunk_rows) - len(self.tail)
            head, rows = rows[:need], rows[need:]
            self.tail = np.concatenate([self.tail, head])
            if len(self.tail) + self.written % self.chunk_rows < self.chunk_rows:
                return
            self._write(self.tail)
            self.tail = None
        offset = self.written % self.chunk_rows
        first = (self.chunk_rows - offset) % self.chunk_rows  # rows up to the next chunk boundary
        if first and len(rows) >= first:
            self._write(rows[:first])
            rows = rows[first:]
        aligned = (len(rows) // self.chunk_rows) * self.chunk_rows if self.written % self.chunk_rows == 0 else 0
        if aligned:
            self._write(rows[:aligned])
        rest = rows[aligned:]
        self.tail = np.array(rest) if len(rest) else None

    def plan(self, offset: int, count: int) -> "RegionPlan":
        """Where ``count`` rows starting at row ``offset`` go, and the whole chunks among them a worker writes itself."""
        if self.raw is None:
            raise StoreError(f"{self.array.path}: only the default uncompressed local layout can be written by several workers")
        start = -(-offset // self.chunk_rows) * self.chunk_rows
        stop = (offset + count) // self.chunk_rows * self.chunk_rows
        if stop <= start:  # no whole chunk inside: every row comes back to this process
            start = stop = offset + count
        else:
            self.reserve(stop)  # before the worker writes, so the rows lie inside the array
        raw = self.raw
        return RegionPlan(ChunkFiles(raw.directory.resolve(), raw.chunk_rows, raw.row_shape, raw.dtype, raw.fill_value), offset, count, start, stop)

    def append_region(self, plan: "RegionPlan", region: "RegionRows") -> None:
        """Append rows whose chunk-aligned middle a worker already wrote (``region.head`` and ``.tail`` are written here)."""
        if self.total != plan.offset:
            raise StoreError(f"{self.array.path}: a worker's rows were planned at row {plan.offset} but the array ends at {self.total}")
        self.append(region.head)
        if plan.stop > plan.start:
            if self.tail is not None or self.written != plan.start:
                raise StoreError(f"{self.array.path}: rows before row {plan.start} are not all written")
            self.written = plan.stop
            self.checksums.extend_chunks(region.chunk_crcs)
        self.append(region.tail)

    def flush(self) -> None:
        """Write the partial tail chunk too (at a checkpoint or the end)."""
        if self.tail is not None:
            tail, self.tail = self.tail, None
            self._write(tail)

    def finalize(self) -> None:
        """Write the tail and trim the array to exactly the rows written."""
        self.flush()
        if self.array.shape[0] != self.written:
            self.array.resize((self.written,) + self.array.shape[1:])

    @property
    def total(self) -> int:
        return self.written + (0 if self.tail is None else len(self.tail))

    def journal_digests(self, rows: int) -> list[int]:
        """Checksums of the chunks entirely below row ``rows`` (what a resumed run keeps)."""
        return self.checksums.digests[: rows // self.chunk_rows]


@dataclass(frozen=True)
class RegionPlan:
    """One sequence's rows ``[offset, offset + count)`` of one bulk array; ``[start, stop)`` are the
    whole chunks among them, which the worker that loaded the sequence writes itself."""

    chunks: ChunkFiles
    offset: int
    count: int
    start: int
    stop: int


@dataclass
class RegionRows:
    """What a worker hands back for one array: the rows of the chunks it did not write, and the CRCs of those it did."""

    head: np.ndarray  # rows [offset, start): they share a chunk with the previous sequence
    tail: np.ndarray  # rows [stop, offset + count): they share a chunk with the next one
    chunk_crcs: list[int]


def write_region(plan: RegionPlan, rows: np.ndarray) -> RegionRows:
    """Worker side: write the whole chunks ``[plan.start, plan.stop)`` of ``rows``; no other writer touches them."""
    if len(rows) != plan.count:
        raise StoreError(f"{plan.chunks.directory}: {len(rows)} rows for a region planned for {plan.count}")
    first, last = plan.start - plan.offset, plan.stop - plan.offset
    middle = rows[first:last]
    if len(middle):
        try:
            plan.chunks.write(plan.start, middle)
        except OSError as err:
            raise StoreError(f"{err.filename or plan.chunks.directory}: cannot write ({err.strerror or err})") from None
    step = plan.chunks.chunk_rows
    crcs = [rows_crc(middle[i:i + step]) for i in range(0, len(middle), step)]
    return RegionRows(np.array(rows[:first]), np.array(rows[last:]), crcs)


def _require_finite(what: str, values: np.ndarray) -> None:
    """Nothing non-finite is written into a store: a StoreError naming ``what`` otherwise."""
    try:
        require_finite(what, values)
    except NonFiniteError as err:
        raise StoreError(str(err)) from None


def sequence_arrays(seq: SourceSequence, n_channels: int, where: str | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The frames, audio, timestamps and validity mask ``seq`` adds to the bulk arrays, checked (shapes, and
    no NaN/Inf in frames or audio: nothing non-finite is written into a store); StoreError naming
    ``where`` (default: the sequence) otherwise."""
    frames = np.ascontiguousarray(seq.frames, dtype=np.float32)
    if frames.ndim != 2 or frames.shape[1] != n_channels:
        raise StoreError(f"{seq.name}: frames have shape {frames.shape}, expected (T, {n_channels})")
    if frames.shape[0] == 0:
        raise StoreError(f"{seq.name}: sequence has no frames")
    audio = np.zeros(0, np.float32) if seq.audio is None else np.ascontiguousarray(seq.audio, dtype=np.float32)
    for what, values in (("audio", audio), ("frames", frames)):
        _require_finite(f"{where or seq.name}: {what}", values)
    stamps = np.full(frames.shape[0], np.nan) if seq.timestamps is None else np.asarray(seq.timestamps, np.float64)
    if stamps.shape != (frames.shape[0],):
        raise StoreError(f"{seq.name}: {stamps.shape[0]} timestamps for {frames.shape[0]} frames")
    valid = np.ones(frames.shape[0], np.uint8) if seq.valid is None else np.asarray(seq.valid, dtype=bool).astype(np.uint8)
    if valid.shape != (frames.shape[0],):
        raise StoreError(f"{seq.name}: validity mask of {valid.shape[0]} entries for {frames.shape[0]} frames")
    return frames, audio, stamps, valid


class DatasetWriter:
    """Append sequences to a new dataset; commit moves it into the store atomically.

    Use as a context manager: a clean exit commits, an exception leaves the partial folder (with its
    last checkpoint) for a resumed run and re-raises.
    """

    def __init__(
        self,
        store: str | Path,
        name: str,
        description: DatasetDescription,
        *,
        provenance: dict[str, Any],
        resume_key: str = "",
        overwrite: bool = False,
        checkpoint_seconds: float = 10.0,
        compressors: Any = "default",
        restart: bool = False,
    ) -> None:
        self.store = Path(store)
        self.name = name
        self.desc = description
        self.provenance = {"command": shlex.join(sys.argv), **provenance}
        self.resume_key = resume_key
        self.overwrite = overwrite
        self.checkpoint_seconds = checkpoint_seconds
        self.compressors = L.default_compressors() if compressors == "default" else compressors
        self._check_target()
        self.path = partial_path(self.store, name)
        self._lock = WriterLock(self.path)  # a second writer of this dataset fails here
        self.n_channels = description.n_channels
        self.rows: list[dict[str, Any]] = []
        self.skipped: list[dict[str, Any]] = []
        self.resumed_from = 0
        self._last_checkpoint = time.monotonic()
        self._stats_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="fdtools-stats")
        self._stats_job: Future | None = None
        self._planned: dict[str, int] | None = None  # end of the rows planned for workers, per bulk array
        if restart and self.path.exists():
            shutil.rmtree(self.path)  # e.g. a source written before the interruption has changed since
        self._open_partial()

    # -- setup ---------------------------------------------------------------------------------

    def _check_target(self) -> None:
        if not self.name or "/" in self.name or self.name.startswith((".", "__")):
            raise StoreError(f"invalid dataset name {self.name!r}")
        if self.store.exists():
            root = self.store / "zarr.json"
            if not root.is_file():
                raise StoreError(f"{self.store}: exists and is not an fdtools store")
            attrs = read_json(root).get("attributes", {}).get(L.ATTRS_KEY, {})
            if attrs.get("format") != L.FORMAT_NAME:
                raise StoreError(f"{self.store}: exists and is not an fdtools store")
            if self.name in attrs.get("datasets", []) and not self.overwrite:
                raise StoreError(f"{self.store}: dataset {self.name!r} already exists (use --overwrite to replace it)")

    def _open_partial(self) -> None:
        journal_path = self.path / JOURNAL
        if journal_path.is_file():
            journal = read_json(journal_path)
            if journal.get("resume_key") == self.resume_key and self.resume_key:
                self._resume(journal)
                return
            shutil.rmtree(self.path)  # different inputs: restart cleanly
        elif self.path.exists():
            shutil.rmtree(self.path)
        self._create_partial()

    def _create_partial(self) -> None:
        group = zarr.open_group(str(self.path), mode="w", zarr_format=3)
        rows = L.frame_chunk_rows(self.n_channels)
        frames = group.create_array(L.FRAMES, shape=(0, self.n_channels), chunks=(rows, self.n_channels), dtype="float32", compressors=self.compressors, fill_value=0.0, dimension_names=("frame", "channel"))
        audio = group.create_array(L.AUDIO, shape=(0,), chunks=(L.AUDIO_CHUNK_SAMPLES,), dtype="float32", compressors=self.compressors, fill_value=0.0, dimension_names=("sample",))
        stamps = group.create_array(L.TIMESTAMPS, shape=(0,), chunks=(max(rows, 4096),), dtype="float64", compressors=self.compressors, fill_value=float("nan"), dimension_names=("frame",))
        valid = group.create_array(L.VALID, shape=(0,), chunks=(max(rows, 4096),), dtype="uint8", compressors=self.compressors, fill_value=0, dimension_names=("frame",))
        self.group = group
        self._frames = _AppendBuffer(frames, rows, 0)
        self._audio = _AppendBuffer(audio, L.AUDIO_CHUNK_SAMPLES, 0)
        self._stamps = _AppendBuffer(stamps, stamps.chunks[0], 0)
        self._valid = _AppendBuffer(valid, valid.chunks[0], 0)
        self.subject_stats: dict[str, RunningStats] = {}
        self._names: set[str] = set()
        self._write_journal()

    def _resume(self, journal: dict[str, Any]) -> None:
        group = zarr.open_group(str(self.path), mode="r+", zarr_format=3)
        self.group = group
        n_frames, n_samples = int(journal["n_frames"]), int(journal["n_samples"])
        frames, audio, stamps, valid = group[L.FRAMES], group[L.AUDIO], group[L.TIMESTAMPS], group[L.VALID]
        frames.resize((n_frames, self.n_channels))  # drop anything written after the checkpoint
        audio.resize((n_samples,))
        stamps.resize((n_frames,))
        valid.resize((n_frames,))
        digests = journal.get("checksums", {})
        self._frames = _AppendBuffer(frames, frames.chunks[0], n_frames, digests.get(L.FRAMES))
        self._audio = _AppendBuffer(audio, audio.chunks[0], n_samples, digests.get(L.AUDIO))
        self._stamps = _AppendBuffer(stamps, stamps.chunks[0], n_frames, digests.get(L.TIMESTAMPS))
        self._valid = _AppendBuffer(valid, valid.chunks[0], n_frames, digests.get(L.VALID))
        self.rows = journal["rows"]
        self.skipped = journal["skipped"]
        stats_file = journal.get("stats_file")
        self.subject_stats = load_stats(self.path / stats_file) if stats_file else {}
        self._names = self._names_from_rows()
        self.resumed_from = len(self.rows) + len(self.skipped)

    # -- appending -----------------------------------------------------------------------------

    def _names_from_rows(self) -> set[str]:
        return {r["name"] for r in self.rows} | {s["name"] for s in self.skipped}

    @property
    def done_names(self) -> set[str]:
        """Names already written or skipped (a resumed ingest does not load them again)."""
        return set(self._names)

    @property
    def source_stamps(self) -> dict[str, str]:
        """Sequence or skipped name -> the source stamp recorded when it was written (resume checks)."""
        return {r["name"]: r["source_stamp"] for r in [*self.rows, *self.skipped] if r.get("source_stamp")}

    def forget_skipped(self, names: set[str]) -> None:
        """Drop skipped entries (their source changed: a resumed ingest tries them again)."""
        self.skipped = [s for s in self.skipped if s["name"] not in names]
        self._names = self._names_from_rows()
        self.resumed_from = len(self.rows) + len(self.skipped)

    def add(self, seq: SourceSequence, notes: dict[str, Any] | None = None, stats: RunningStats | None = None,
            source_stamp: str | None = None) -> None:
        """Append one aligned sequence (frames (T, C) float32, audio at 16 kHz).

        ``stats``: the sequence's statistics when the caller already computed them (ingest workers
        do, so the writer's process only writes); otherwise they are computed here.
        """
        if seq.name in self._names:
            raise StoreError(f"{seq.name}: duplicate sequence name in dataset {self.name!r}")
        frames, audio, stamps, valid = sequence_arrays(seq, self.n_channels, f"{self.name}/{seq.name}")
        if self.desc.kind == "vertex" and seq.subject not in self.desc.templates:
            raise StoreError(f"{seq.name}: no template for subject {seq.subject!r}")
        self._require_template_finite(seq)
        row = self._row(seq, notes, self._frames.total, int(frames.shape[0]), int(audio.shape[0]))
        if source_stamp:
            row["source_stamp"] = source_stamp  # journal only; not a table column
        filled = int(frames.shape[0] - int(valid.sum()))
        if filled:
            row["notes"] = {**row["notes"], "filled_frames": filled}
        self._wait_stats()
        subject_stats = self.subject_stats.setdefault(seq.subject, RunningStats(self.n_channels))
        if stats is not None:
            if stats.count != frames.shape[0] or stats.n_channels != self.n_channels:
                raise StoreError(f"{seq.name}: statistics cover {stats.count} x {stats.n_channels}, frames are {frames.shape}")
            subject_stats.merge(stats)
        else:
            self._stats_job = self._stats_pool.submit(subject_stats.update, frames)  # overlaps with the chunk writes
        self._frames.append(frames)
        self._audio.append(audio)
        self._stamps.append(stamps)
        self._valid.append(valid)
        self.rows.append(to_jsonable(row))
        self._names.add(seq.name)
        if time.monotonic() - self._last_checkpoint > self.checkpoint_seconds:
            self.checkpoint()

    def _require_template_finite(self, seq: SourceSequence) -> None:
        if self.desc.kind == "vertex" and seq.subject in self.desc.templates:
            _require_finite(f"{self.name}/{seq.name}: template of {seq.subject}", self.desc.templates[seq.subject])

    def plan_regions(self, n_frames: int, n_samples: int) -> dict[str, RegionPlan]:
        """Plan where the next sequence (in order) goes, before its worker writes it (``--executor dask``).

        Plans run ahead of :meth:`add_regions`; they must be added in the order they were planned.
        """
        if self._planned is None:
            self._planned = {name: buf.total for name, buf in zip(L.CHECKSUMMED, self._buffers())}
        plans = {}
        for name, buf, count in zip(L.CHECKSUMMED, self._buffers(), (n_frames, n_samples, n_frames, n_frames)):
            plans[name] = buf.plan(self._planned[name], count)
            self._planned[name] += count
        return plans

    def add_regions(self, seq: SourceSequence, plans: dict[str, RegionPlan], regions: dict[str, RegionRows], *, filled: int,
                    stats: RunningStats, source_stamp: str | None = None) -> None:
        """Add a sequence whose whole chunks a worker wrote (see :func:`write_region`); ``seq`` carries only its metadata."""
        if seq.name in self._names:
            raise StoreError(f"{seq.name}: duplicate sequence name in dataset {self.name!r}")
        if self.desc.kind == "vertex" and seq.subject not in self.desc.templates:
            raise StoreError(f"{seq.name}: no template for subject {seq.subject!r}")
        self._require_template_finite(seq)
        n_frames, n_samples = plans[L.FRAMES].count, plans[L.AUDIO].count
        if stats.count != n_frames or stats.n_channels != self.n_channels:
            raise StoreError(f"{seq.name}: statistics cover {stats.count} x {stats.n_channels}, frames are ({n_frames}, {self.n_channels})")
        row = self._row(seq, None, self._frames.total, n_frames, n_samples)
        if source_stamp:
            row["source_stamp"] = source_stamp
        if filled:
            row["notes"] = {**row["notes"], "filled_frames": filled}
        self._wait_stats()
        self.subject_stats.setdefault(seq.subject, RunningStats(self.n_channels)).merge(stats)
        for name, buf in zip(L.CHECKSUMMED, self._buffers()):
            buf.append_region(plans[name], regions[name])
        self.rows.append(to_jsonable(row))
        self._names.add(seq.name)
        if time.monotonic() - self._last_checkpoint > self.checkpoint_seconds:
            self.checkpoint()

    def add_streamed(self, seq: SourceSequence, chunks: Iterable[np.ndarray], notes: dict[str, Any] | None = None) -> int:
        """Append one sequence whose frames arrive in chunks ``(n, C)`` (``seq.frames`` is ignored;
        ``seq.timestamps`` and ``seq.valid``, when set, cover the whole sequence).

        Memory stays at one chunk whatever the sequence's length. Returns the frame count. An
        exception while chunks arrive leaves this writer unusable (close it; nothing is committed).
        """
        if seq.name in self._names:
            raise StoreError(f"{seq.name}: duplicate sequence name in dataset {self.name!r}")
        if self.desc.kind == "vertex" and seq.subject not in self.desc.templates:
            raise StoreError(f"{seq.name}: no template for subject {seq.subject!r}")
        audio = np.zeros(0, np.float32) if seq.audio is None else np.ascontiguousarray(seq.audio, dtype=np.float32)
        _require_finite(f"{self.name}/{seq.name}: audio", audio)
        self._require_template_finite(seq)
        # seq.timestamps and seq.valid, when given, cover the whole sequence; they are sliced chunk by chunk
        stamps = None if seq.timestamps is None else np.asarray(seq.timestamps, np.float64)
        valid = None if seq.valid is None else np.asarray(seq.valid, dtype=bool).astype(np.uint8)
        self._wait_stats()
        subject_stats = self.subject_stats.setdefault(seq.subject, RunningStats(self.n_channels))
        frame_offset, count = self._frames.total, 0
        for chunk in chunks:
            chunk = np.ascontiguousarray(chunk, dtype=np.float32)
            if chunk.ndim != 2 or chunk.shape[1] != self.n_channels:
                raise StoreError(f"{seq.name}: frames have shape {chunk.shape}, expected (T, {self.n_channels})")
            n = chunk.shape[0]
            _require_finite(f"{self.name}/{seq.name}: frames {count}..{count + n - 1}", chunk)
            for given, what in ((stamps, "timestamps"), (valid, "validity mask entries")):
                if given is not None and len(given) < count + n:
                    raise StoreError(f"{seq.name}: {len(given)} {what} for more frames than that")
            subject_stats.update(chunk)
            self._frames.append(chunk)
            self._stamps.append(np.full(n, np.nan) if stamps is None else stamps[count:count + n])
            self._valid.append(np.ones(n, np.uint8) if valid is None else valid[count:count + n])
            count += n
        if count == 0:
            raise StoreError(f"{seq.name}: sequence has no frames")
        for given, what in ((stamps, "timestamps"), (valid, "validity mask entries")):
            if given is not None and len(given) != count:
                raise StoreError(f"{seq.name}: {len(given)} {what} for {count} frames")
        row = self._row(seq, notes, frame_offset, count, int(audio.shape[0]))
        filled = 0 if valid is None else int(count - int(valid.sum()))
        if filled:
            row["notes"] = {**row["notes"], "filled_frames": filled}
        self._audio.append(audio)
        self.rows.append(to_jsonable(row))
        self._names.add(seq.name)
        return count

    def _row(self, seq: SourceSequence, notes: dict[str, Any] | None, frame_offset: int, frame_count: int, audio_count: int) -> dict[str, Any]:
        """The sequence-table row of ``seq`` (its audio starts at the current end of the audio array)."""
        return {
            "name": seq.name, "subject": seq.subject, "sentence": seq.sentence, "labels": seq.labels,
            "source_file": seq.source_file, "source_sha256": seq.source_sha256, "audio_file": seq.audio_file,
            "notes": {**seq.notes, **(notes or {})}, "frame_offset": frame_offset, "frame_count": frame_count,
            "audio_offset": self._audio.total, "audio_count": audio_count,
            "audio_source_rate": int(seq.audio_source_rate or 0), "fps": float(seq.fps),
        }

    def _wait_stats(self) -> None:
        if self._stats_job is not None:
            self._stats_job.result()
            self._stats_job = None

    def skip(self, name: str, source: str, reason: str, source_stamp: str | None = None) -> None:
        """Record a sequence that could not be read (``--skip-bad``)."""
        self.skipped.append({"name": name, "source": source, "reason": reason, **({"source_stamp": source_stamp} if source_stamp else {})})
        self._names.add(name)

    def checkpoint(self) -> None:
        """Flush everything and record it in the journal: a resumed run continues from here."""
        for buf in self._buffers():
            buf.flush()
        self._wait_stats()
        # The stats file is named by its row count and referenced from the journal, so a crash
        # between the two writes can never pair statistics with the wrong set of rows.
        stats_file = f"subject_stats.{len(self.rows)}.npz"
        save_stats(self.path / stats_file, self.subject_stats)
        self._write_journal(stats_file)
        for old in self.path.glob("subject_stats.*.npz"):
            if old.name != stats_file:
                old.unlink(missing_ok=True)
        self._last_checkpoint = time.monotonic()

    def _buffers(self) -> tuple[_AppendBuffer, ...]:
        return (self._frames, self._audio, self._stamps, self._valid)

    def _write_journal(self, stats_file: str | None = None) -> None:
        # Counts come from the rows, so frames of a half-added sequence are truncated on resume.
        n_frames = sum(r["frame_count"] for r in self.rows)
        n_samples = sum(r["audio_count"] for r in self.rows)
        checksums = {L.FRAMES: self._frames.journal_digests(n_frames), L.AUDIO: self._audio.journal_digests(n_samples),
                     L.TIMESTAMPS: self._stamps.journal_digests(n_frames), L.VALID: self._valid.journal_digests(n_frames)}
        write_json_atomic(
            self.path / JOURNAL,
            {"resume_key": self.resume_key, "n_frames": n_frames, "n_samples": n_samples, "rows": self.rows, "skipped": self.skipped,
             "stats_file": stats_file, "checksums": checksums},
        )

    # -- finishing -----------------------------------------------------------------------------

    def _write_static(self) -> dict[str, Any]:
        """Write the sequence table, templates, topology, regions and stats; return the dataset attrs."""
        desc, group = self.desc, self.group
        n = len(self.rows)
        seqs = group.require_group(L.SEQUENCES)
        for col in L.TABLE_COLUMNS:
            values = [r[col] for r in self.rows]
            if col in L.JSON_COLUMNS:
                data = np.array([json.dumps(v, sort_keys=True) for v in values], dtype=object)
                dtype: Any = str
            elif col in L.STRING_COLUMNS:
                data = np.array(["" if v is None else str(v) for v in values], dtype=object)
                dtype = str
            elif col in L.INT_COLUMNS:
                data, dtype = np.array(values, dtype=np.int64), "int64"
            else:
                data, dtype = np.array(values, dtype=np.float64), "float64"
            arr = seqs.create_array(col, shape=(n,), chunks=(max(1, n),), dtype=dtype, overwrite=True)
            if n:
                arr[:] = data
        sums = group.require_group(L.CHECKSUMS)
        for array_name, buf in zip(L.CHECKSUMMED, self._buffers()):
            digests = np.array(buf.checksums.final(), dtype=np.uint32)
            carr = sums.create_array(array_name, shape=digests.shape, chunks=(max(1, len(digests)),), dtype="uint32", overwrite=True)
            if len(digests):
                carr[:] = digests
        subjects = sorted({r["subject"] for r in self.rows})
        attrs: dict[str, Any] = {
            "format": L.DATASET_FORMAT_NAME,
            "version": L.FORMAT_VERSION,
            "name": self.name,
            "kind": desc.kind,
            "fps": float(desc.fps),
            "units": desc.units,
            "coordinates": desc.coordinates,
            "normalization": desc.normalization,
            "source_format": desc.source_format,
            "n_channels": self.n_channels,
            "audio_sample_rate": L.AUDIO_SAMPLE_RATE,
            "n_sequences": n,
            "n_frames": self._frames.written,
            "n_samples": self._audio.written,
            "subjects": subjects,
            "frame_alignment": "frame i of a sequence is aligned to audio time i / fps",
            "n_filled_frames": sum(int(r["notes"].get("filled_frames", 0)) for r in self.rows),
            "checksums": {"algorithm": L.CHECKSUM_ALGORITHM, "arrays": list(L.CHECKSUMMED), "of": "each chunk's logical rows, little-endian"},
            "stats": {"count": 0, "names": list(L.STAT_NAMES)},
            "splits": {},
            "features": {},
            "complete": True,
            "provenance": {**self.provenance, "skipped": self.skipped, "fdtools_version": __version__, "created": now_iso()},
            "extra": desc.extra,
        }
        if desc.kind == "vertex":
            used = [s for s in sorted(desc.templates) if s in set(subjects)] or sorted(desc.templates)
            tmpl = np.stack([np.asarray(desc.templates[s], np.float32) for s in used]) if used else np.zeros((0, desc.n_vertices, 3), np.float32)
            arr = group.create_array(L.TEMPLATES, shape=tmpl.shape, chunks=(1,) + tmpl.shape[1:], dtype="float32", overwrite=True, dimension_names=("subject", "vertex", "xyz"))
            arr[:] = tmpl
            attrs.update(n_vertices=int(desc.n_vertices), topology_id=desc.topology_id, template_subjects=used)
            if desc.faces is not None:
                faces = np.asarray(desc.faces, np.int32)
                farr = group.create_array(L.FACES, shape=faces.shape, chunks=faces.shape, dtype="int32", overwrite=True)
                farr[:] = faces
            regions = group.require_group(L.REGIONS)
            region_meta = {}
            for rname, region in sorted(desc.regions.items()):
                idx = np.asarray(region.indices, np.int64)
                rarr = regions.create_array(rname, shape=idx.shape, chunks=(max(1, len(idx)),), dtype="int64", overwrite=True)
                rarr[:] = idx
                region_meta[rname] = {"count": int(len(idx)), "source": region.source, "threshold": region.threshold}
            attrs["regions"] = region_meta
        else:
            attrs.update(channel_names=list(desc.channel_names or []), channel_groups=desc.channel_groups)
            if desc.channel_ranges:
                attrs["channel_ranges"] = {k: list(v) for k, v in desc.channel_ranges.items()}
        self._wait_stats()
        total = RunningStats(self.n_channels)
        for stats in self.subject_stats.values():
            total.merge(stats)
        attrs["stats"]["count"] = total.count
        groups = [(L.STATS, total)]
        if desc.kind == "vertex":
            displacement = RunningStats(self.n_channels)
            for subject, stats in self.subject_stats.items():
                displacement.merge(stats.shifted(np.asarray(desc.templates[subject], np.float64)))
            groups.append((L.STATS_DISPLACEMENT, displacement))
        for gname, stats in groups:
            sg = group.require_group(gname)
            for sname, values in stats.as_arrays().items():
                sarr = sg.create_array(sname, shape=(self.n_channels,), chunks=(self.n_channels,), dtype="float64", overwrite=True)
                sarr[:] = values
        return attrs

    def commit(self) -> Path:
        """Finish the dataset and move it into the store; returns the store path."""
        try:
            with metadata_lock(self.store):
                committed = self._commit()
                refresh_consolidated(self.store)  # a consolidated store stays consolidated
                return committed
        finally:
            self._lock.release()

    def _commit(self) -> Path:
        if not self.rows:
            raise StoreError(f"{self.name}: no sequence could be written" + (f" ({len(self.skipped)} skipped)" if self.skipped else ""))
        for buf in self._buffers():
            buf.finalize()
        attrs = self._write_static()
        self.group.attrs[L.ATTRS_KEY] = to_jsonable(attrs)
        self._stats_pool.shutdown()
        (self.path / JOURNAL).unlink(missing_ok=True)
        for leftover in self.path.glob("subject_stats.*.npz"):
            leftover.unlink()
        summary = {"dataset": self.name, **{k: attrs["provenance"][k] for k in ("command", "created", "fdtools_version", "source_root") if k in attrs["provenance"]}, "skipped": len(self.skipped)}
        if not self.store.exists():
            staging = self.store.parent / f".{self.store.name}.{uuid.uuid4().hex[:8]}.new"
            root = zarr.open_group(str(staging), mode="w", zarr_format=3)
            root.attrs[L.ATTRS_KEY] = {"format": L.FORMAT_NAME, "version": L.FORMAT_VERSION, "created": now_iso(), "datasets": [], "provenance": []}
            os.replace(self.path, staging / self.name)
            _list_dataset(staging, self.name, summary)
            try:
                os.rename(staging, self.store)
            except OSError:  # someone created the store meanwhile: fall back to adding into it
                os.replace(staging / self.name, self.path)
                shutil.rmtree(staging, ignore_errors=True)
                return self._commit_into_existing(summary)
            return self.store
        return self._commit_into_existing(summary)

    def _commit_into_existing(self, summary: dict[str, Any]) -> Path:
        target = self.store / self.name
        trash = None
        if target.exists():
            listed = self.name in read_json(self.store / "zarr.json").get("attributes", {}).get(L.ATTRS_KEY, {}).get("datasets", [])
            if listed and not self.overwrite:
                raise StoreError(f"{self.store}: dataset {self.name!r} already exists (use --overwrite to replace it)")
            trash = self.store.parent / f".{self.store.name}.{self.name}.{uuid.uuid4().hex[:8]}.old"
            os.replace(target, trash)  # an unlisted folder is debris of an interrupted commit
        os.replace(self.path, target)
        _list_dataset(self.store, self.name, summary)
        if trash is not None:
            shutil.rmtree(trash, ignore_errors=True)
        return self.store

    def __enter__(self) -> "DatasetWriter":
        return self

    def close(self) -> None:
        """Give up without committing: checkpoint what was fully written (for a resumed run) and unlock."""
        try:
            self.checkpoint()
        except Exception:  # closing after a failure must not mask it
            pass
        self._stats_pool.shutdown()
        self._lock.release()

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.close()


def _list_dataset(store: Path, name: str, summary: dict[str, Any]) -> None:
    def update(attrs: dict) -> dict:
        datasets = [d for d in attrs.get("datasets", []) if d != name] + [name]
        return {**attrs, "datasets": datasets, "updated": now_iso(), "provenance": list(attrs.get("provenance", [])) + [summary]}

    update_zarr_attrs(store, L.ATTRS_KEY, update)
