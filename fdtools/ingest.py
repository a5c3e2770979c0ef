"""Ingest: run a source-format reader over a tree and write one dataset into a store.

The pipeline is the same for every format::

    reader.describe()  ->  reader.items()  ->  [load + align + stats] in a process pool  ->  write

Workers parse, align and summarise sequences but never touch the store; the single writer in this
process appends to it in order, so no two processes ever write the same chunk. With ``--executor
dask`` (:mod:`fdtools._dask`) workers also write the whole chunks inside their own sequences, at rows
this process planned in order, and hand back only the rows of chunks shared with a neighbour. At most ``workers + 1`` loaded sequences are in flight, so
memory does not grow with the dataset.

Audio/frame alignment, the one rule for all formats (:func:`align_audio_and_frames`): frame i sits
at ``i / fps`` seconds, and **every frame whose time lies inside the audio is kept**. Sample-rate
rounding (VOCASET 22 kHz, BIWI 44.1 kHz, BEAT wavs written to the frame count) often leaves the audio
a fraction of a sample or frame short of the last frame's end; that sub-frame remainder is padded
with silence and recorded (``padded_samples``), so no ground-truth frame is lost to rounding. Only a
real mismatch, more than half a frame, trims anything: frames past the end of the audio
(``trimmed_frames``) or audio past the last frame (``trimmed_samples``); audio longer by up to half
a frame is rounding and is cut silently but still recorded. Each sequence's notes carry the
amounts and ``alignment`` = ``exact`` | ``rounding`` | ``padded`` | ``trimmed``. A mismatch above ``max_mismatch``
seconds (default 0.5 s) is still trimmed but raises a warning, listed in the report and the store's
provenance. Audio covering less than ``MIN_AUDIO_FRACTION`` (half) of its frames' duration is refused:
such a file does not belong to those frames (a truncated copy, the wrong take), and trimming would
throw most of the frames away.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import sys
import time
import warnings
from collections import deque
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from fdtools.errors import ConfigError, FdtoolsDataWarning, FormatError, SourceNotFoundError
from fdtools.formats import get_reader
from fdtools.formats.base import DatasetDescription, FormatReader, SourceItem, SourceSequence
from fdtools.store.layout import AUDIO_SAMPLE_RATE
from fdtools.store.stats import RunningStats
from fdtools.store.writer import DatasetWriter

DEFAULT_MAX_MISMATCH = 0.5
MIN_AUDIO_FRACTION = 0.5  # audio shorter than this share of its frames is refused, not trimmed
# bumped when the alignment rule changes, so an interrupted ingest never resumes under another rule
ALIGNMENT_RULE = "keep frames inside the audio; pad the sub-frame remainder; trim real mismatches"


@dataclass
class IngestReport:
    """What an ingest did; printed by the CLI (``--json`` gives this as a dict)."""

    store: str
    dataset: str
    format: str
    n_sequences: int = 0
    n_frames: int = 0
    n_samples: int = 0
    skipped: list[dict[str, Any]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    resumed_from: int = 0
    n_filled_frames: int = 0  # frames filled by a reader (tracking loss, gaps); 0 in the validity mask
    # sequences per alignment outcome (exact, rounding, padded, trimmed, none) and the totals
    alignment: dict[str, int] = field(default_factory=dict)
    padded_samples: int = 0
    trimmed_frames: int = 0
    seconds: float = 0.0
    source_bytes: int = 0

    def as_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["source_mb_per_s"] = self.source_bytes / 1e6 / self.seconds if self.seconds else None
        d["frames_per_s"] = self.n_frames / self.seconds if self.seconds else None
        return d


def align_audio_and_frames(seq: SourceSequence, max_mismatch: float = DEFAULT_MAX_MISMATCH) -> tuple[SourceSequence, str | None]:
    """Apply the alignment rule (see the module docstring). Returns (sequence, warning)."""
    if seq.audio is None or len(seq.audio) == 0:
        return replace(seq, notes={**seq.notes, "audio": "none"}), None
    n_frames, n_samples = len(seq.frames), len(seq.audio)
    samples_per_frame = AUDIO_SAMPLE_RATE / seq.fps
    frame_seconds, audio_seconds = n_frames / seq.fps, n_samples / AUDIO_SAMPLE_RATE
    # frame i is inside the audio when i * samples_per_frame < n_samples (one-sample tolerance for
    # the resampler's rounding); the count of such frames is ceil(n_samples / samples_per_frame)
    keep_frames = min(n_frames, int(np.ceil((n_samples - 1e-3) / samples_per_frame)))
    if keep_frames == 0:
        raise FormatError(seq.audio_file or seq.source_file, f"audio ({audio_seconds:.3f} s) is shorter than one frame")
    if audio_seconds < MIN_AUDIO_FRACTION * frame_seconds:
        raise FormatError(seq.audio_file or seq.source_file,
                          f"audio ({audio_seconds:.3f} s) covers under {MIN_AUDIO_FRACTION:.0%} of its {n_frames} frames "
                          f"({frame_seconds:.3f} s): not the audio of these frames (truncated, or another take's)")
    keep_samples = int(round(keep_frames * samples_per_frame))
    padded = max(0, keep_samples - n_samples)
    audio = seq.audio[:keep_samples]
    if padded:
        audio = np.concatenate([audio, np.zeros(padded, dtype=audio.dtype)])
    mismatch_frames = (n_samples - n_frames * samples_per_frame) / samples_per_frame
    trimmed_frames, trimmed_samples = n_frames - keep_frames, max(0, n_samples - keep_samples)
    if abs(mismatch_frames) < 1e-9:
        kind = "exact"
    elif abs(mismatch_frames) <= 0.5:
        kind = "rounding"
    elif trimmed_frames == 0 and trimmed_samples == 0:
        kind = "padded"  # short by more than half a frame, but the last frame still starts inside the audio
    else:
        kind = "trimmed"
    notes = {**seq.notes, "alignment": kind, "trimmed_frames": trimmed_frames, "trimmed_samples": trimmed_samples,
             "padded_samples": padded, "audio_minus_frames_s": round(audio_seconds - frame_seconds, 6),
             "audio_minus_frames_frames": round(mismatch_frames, 4)}
    warning = None
    if abs(audio_seconds - frame_seconds) > max_mismatch:
        warning = f"{seq.source_file}: audio is {audio_seconds:.2f} s but frames cover {frame_seconds:.2f} s; trimmed to the overlap"
        notes["alignment_warning"] = warning
    stamps = seq.timestamps[:keep_frames] if seq.timestamps is not None else None
    valid = seq.valid[:keep_frames] if seq.valid is not None else None
    return replace(seq, frames=seq.frames[:keep_frames], audio=audio, timestamps=stamps, valid=valid, notes=notes), warning


def check_description(desc: DatasetDescription, where: str) -> None:
    """Fail early when a reader's description is inconsistent (bad template shape, face indices...)."""
    if desc.kind == "vertex":
        if not desc.n_vertices:
            raise FormatError(where, "vertex dataset without a vertex count")
        for subject, tmpl in desc.templates.items():
            if np.asarray(tmpl).shape != (desc.n_vertices, 3):
                raise FormatError(where, f"template of {subject} has shape {np.asarray(tmpl).shape}, expected ({desc.n_vertices}, 3)")
        if desc.faces is not None and len(desc.faces) and (np.min(desc.faces) < 0 or np.max(desc.faces) >= desc.n_vertices):
            raise FormatError(where, f"face indices outside 0..{desc.n_vertices - 1}")
        for rname, region in desc.regions.items():
            idx = np.asarray(region.indices)
            if len(idx) and (idx.min() < 0 or idx.max() >= desc.n_vertices):
                raise FormatError(region.source or where, f"region {rname!r} has indices outside 0..{desc.n_vertices - 1}")
    else:
        names = desc.channel_names or []
        if not names or len(set(names)) != len(names):
            raise FormatError(where, "rig dataset needs unique channel names")
        for group, members in desc.channel_groups.items():
            missing = sorted(set(members) - set(names))
            if missing:
                raise FormatError(where, f"channel group {group!r} names unknown channels {missing[:5]}")


@dataclass
class LoadedSequence:
    """What a worker hands the writer: the aligned sequence, its alignment warning and its stats."""

    sequence: SourceSequence
    warning: str | None
    stats: RunningStats
    fill_warning: str | None = None  # frames the reader filled (tracking loss, gaps), counted


@dataclass(frozen=True)
class DatasetChecks:
    """What every loaded sequence must agree with (from the reader's description)."""

    fps: float
    channel_ranges: tuple[tuple[int, str, float, float], ...] = ()  # (column, name, low, high)
    root: str = ""
    follow_symlinks: bool = True

    @classmethod
    def of(cls, desc: DatasetDescription, root: Path, follow_symlinks: bool) -> "DatasetChecks":
        names = desc.channel_names or []
        ranges = tuple((i, n, float(desc.channel_ranges[n][0]), float(desc.channel_ranges[n][1]))
                       for i, n in enumerate(names) if desc.channel_ranges and n in desc.channel_ranges)
        return cls(float(desc.fps), ranges, str(root), follow_symlinks)


# Values may leave a channel's declared range by this fraction of its width (exporters overshoot a little).
RANGE_TOLERANCE = 0.05


def check_sequence(seq: SourceSequence, checks: DatasetChecks, path: str) -> None:
    """FormatError naming the file when a sequence disagrees with its dataset: frame rate, value ranges."""
    if checks.fps > 0 and abs(seq.fps - checks.fps) > 1e-3 * checks.fps:
        raise FormatError(path, f"frames are at {seq.fps:g} fps but the dataset is {checks.fps:g} fps; ingest such takes as a separate dataset (or give --fps)")
    frames = np.asarray(seq.frames)
    for column, name, low, high in checks.channel_ranges:
        slack = RANGE_TOLERANCE * (high - low)
        values = frames[:, column] if seq.valid is None else frames[np.asarray(seq.valid, bool), column]
        if values.size and (values.min() < low - slack or values.max() > high + slack):
            worst = float(values.min()) if values.min() < low - slack else float(values.max())
            raise FormatError(path, f"channel {name} holds {worst:g}, outside its range [{low:g}, {high:g}]")


def _item_path(reader: FormatReader, item: SourceItem) -> str:
    return str(Path(reader.root) / item.paths[0]) if item.paths else str(reader.root)


def _load(reader: FormatReader, item: SourceItem, max_mismatch: float, checks: DatasetChecks | None = None) -> LoadedSequence | FormatError:
    """Parse, check, align and summarise one sequence; runs in a worker, so the writer only writes."""
    try:
        if checks is not None and not checks.follow_symlinks:
            for path, target in outside_links(Path(checks.root), item)[:1]:
                raise FormatError(path, f"symlink leaves the source tree (to {target}); pass --follow-symlinks to read it")
        loaded = reader.load(item)
        if checks is not None:
            check_sequence(loaded, checks, _item_path(reader, item))
        seq, warning = align_audio_and_frames(loaded, max_mismatch)
    except FormatError as err:  # returned, not raised, so the parent decides (skip or fail)
        return err
    except SourceNotFoundError as err:  # a file the item names vanished or is missing
        return FormatError(_item_path(reader, item), str(err))
    except MemoryError:
        return FormatError(_item_path(reader, item), "too large to load into memory")
    except (OSError, ValueError, TypeError, IndexError, KeyError, OverflowError, RecursionError, EOFError, UnicodeError) as err:
        # a reader bug or an input it did not anticipate: still name the file, never a bare traceback
        return FormatError(_item_path(reader, item), f"unreadable ({type(err).__name__}: {err})")
    seq.frames = np.ascontiguousarray(seq.frames, dtype=np.float32)
    stats = RunningStats(seq.frames.shape[1] if seq.frames.ndim == 2 else 0)
    stats.update(seq.frames)
    fill_warning = None
    if seq.valid is not None and not np.all(seq.valid):
        filled = int(len(seq.valid) - np.count_nonzero(seq.valid))
        fill_warning = f"{seq.source_file}: {filled} of {len(seq.valid)} frames filled ({_fill_reason(seq.notes)}); marked invalid in the store"
    return LoadedSequence(seq, warning, stats, fill_warning)


@dataclass
class WrittenSequence:
    """What a Dask worker hands back after writing a sequence's whole chunks itself (``--executor dask``)."""

    sequence: SourceSequence  # metadata only: frames, audio, timestamps and mask were written or are in ``regions``
    regions: dict[str, Any]  # bulk array -> RegionRows (the rows of the chunks shared with neighbours)
    filled: int
    warning: str | None
    stats: RunningStats
    fill_warning: str | None = None
    plans: dict[str, Any] = field(default_factory=dict)  # set by the client: where the regions were planned


def _loaded_counts(loaded: LoadedSequence | FormatError) -> tuple[int, int] | FormatError:
    """(frames, samples) of a loaded sequence, so the client can plan its regions; the error otherwise."""
    if isinstance(loaded, FormatError):
        return loaded
    seq = loaded.sequence
    return int(len(seq.frames)), 0 if seq.audio is None else int(len(seq.audio))


def _write_loaded(loaded: LoadedSequence, plans: dict[str, Any], n_channels: int) -> WrittenSequence:
    """Worker side of ``--executor dask``: write the whole chunks of a loaded sequence, return the rest."""
    from fdtools.store import layout as L
    from fdtools.store.writer import sequence_arrays, write_region

    seq = loaded.sequence
    arrays = dict(zip(L.CHECKSUMMED, sequence_arrays(seq, n_channels)))
    regions = {name: write_region(plans[name], rows) for name, rows in arrays.items()}
    filled = int(len(arrays[L.VALID]) - int(arrays[L.VALID].sum()))
    meta = replace(seq, frames=np.zeros((0, n_channels), np.float32), audio=None, timestamps=None, valid=None)
    return WrittenSequence(meta, regions, filled, loaded.warning, loaded.stats, loaded.fill_warning)


WRITE_DRAIN_TIMEOUT_S = 300  # how long a failed or interrupted Dask ingest waits for the writes already running


def _dask_ingest(reader: Any, todo: list, max_mismatch: float, checks: Any, writer: Any, handle: Callable[[Any, Any], None], *,
                workers: int, scheduler: str | None) -> None:
    """Load and write ``todo`` on Dask workers, handing each result to ``handle`` in item order.

    Ingest runs three small tasks per source item: *load* (parse, check, align, summarise; the result
    stays in the worker's memory), *counts* (its frame and sample counts, sent to this process), and
    *write* (on the worker holding the loaded item). Between counts and write this process plans, in item
    order, where the item's rows go in each flat array; the worker then writes the whole chunks inside
    that range itself and sends back only the rows of the (at most two) chunks it shares with its
    neighbours, with the checksums of the chunks it wrote. This process writes those shared chunks, the
    sequence table, the merged statistics, checksums and metadata, and commits as the serial path does.
    So no two writers ever touch one chunk, and the bytes are the serial path's.

    A worker that dies is replaced by the cluster and its tasks rerun from their inputs (loading is
    deterministic and a whole-chunk write is idempotent), so nothing is lost and nothing written twice
    differs. At most ``2 x (threads + 1)`` items are in flight, so memory is bounded by the item size.
    """
    from fdtools._dask import dask_client, slots, task_result, wait_quietly

    if not todo:
        return
    with dask_client(scheduler, workers) as client:
        in_flight = slots(client) + 1  # per stage: loading, and loaded but not yet written
        queue = iter(todo)
        loading: deque = deque()  # (item, load future, counts future), in item order
        writing: deque = deque()  # (item, plans, write future), in item order

        def submit_next() -> None:
            item = next(queue, None)
            if item is not None:
                loaded = client.submit(_load, reader, item, max_mismatch, checks, pure=False)
                loading.append((item, loaded, client.submit(_loaded_counts, loaded, pure=False)))

        def finish_oldest_write() -> None:
            item, plans, future = writing.popleft()
            written: WrittenSequence = task_result(future, reader, item, _item_path)
            written.plans = plans
            handle(item, written)

        try:
            for _ in range(in_flight):
                submit_next()
            while loading or writing:
                if loading:
                    item, loaded, counts_future = loading.popleft()
                    counts = task_result(counts_future, reader, item, _item_path)
                    if isinstance(counts, FormatError):
                        while writing:  # results reach the writer in item order
                            finish_oldest_write()
                        handle(item, counts)
                    else:
                        plans = writer.plan_regions(*counts)
                        writing.append((item, plans, client.submit(_write_loaded, loaded, plans, writer.n_channels, pure=False)))
                    del loaded, counts_future  # the worker frees the loaded item once its write is done
                    submit_next()
                if writing and (len(writing) >= in_flight or not loading):
                    finish_oldest_write()
        finally:  # on an error or an interrupt: nothing may still be writing when this returns
            for _, loaded, counts_future in loading:
                loaded.cancel()
                counts_future.cancel()
            # a running task cannot be stopped, and a write finishing after a resumed run truncated the
            # partial dataset would leave debris: let the planned writes end (they are few) first
            wait_quietly([future for _, _, future in writing], WRITE_DRAIN_TIMEOUT_S)
            for _, _, future in writing:
                future.cancel()
            loading.clear()
            writing.clear()


def _fill_reason(notes: dict[str, Any]) -> str:
    parts = [f"{notes[k]} {label}" for k, label in (("tracking_loss_rows", "tracking-loss rows"), ("dropped_rows", "dropped rows"),
                                                    ("interpolated_frames", "missing frames")) if notes.get(k)]
    return ", ".join(parts) or "missing frames"


def _watch_parent(parent_pid: int) -> None:
    """Worker initializer: exit when the ingesting process is gone (no orphans after a kill -9)."""
    import threading

    def watch() -> None:
        while True:
            time.sleep(0.5)
            try:
                os.kill(parent_pid, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:  # the pid was reused by another user's process: ours is gone
                os._exit(1)

    threading.Thread(target=watch, name="fdtools-parent-watch", daemon=True).start()


def _parallel_load(reader: FormatReader, todo: list[SourceItem], workers: int, max_mismatch: float, checks: DatasetChecks,
                   handle: Callable[[SourceItem, Any], None]) -> None:
    """Load ``todo`` in ``workers`` processes, handing results to ``handle`` in order (bounded in flight)."""
    context = multiprocessing.get_context("forkserver")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_watch_parent, initargs=(os.getpid(),))
    pending: deque[tuple[SourceItem, Future]] = deque()
    try:
        queue = iter(todo)
        for item in queue:
            pending.append((item, pool.submit(_load, reader, item, max_mismatch, checks)))
            if len(pending) >= workers + 1:
                break
        while pending:
            item, future = pending.popleft()
            try:
                result = future.result()
            except BrokenProcessPool as err:  # a worker died (killed, out of memory, crashed in C code)
                raise FormatError(_item_path(reader, item), f"the reader process died while loading this item ({err})") from None
            handle(item, result)
            nxt = next(queue, None)
            if nxt is not None:
                pending.append((nxt, pool.submit(_load, reader, nxt, max_mismatch, checks)))
    finally:
        for _, future in pending:
            future.cancel()
        pool.shutdown(wait=True, cancel_futures=True)


def _item_files(root: Path, item: SourceItem) -> list[Path]:
    """The files an item reads: its paths, and the files directly inside those that are folders."""
    files: list[Path] = []
    for rel in item.paths:
        path = root / rel
        if path.is_dir():
            files += sorted(p for p in path.iterdir() if not p.is_dir())
        else:
            files.append(path)
    return files


def source_stamp(root: Path, item: SourceItem) -> str:
    """Size and modification time of every file an item reads, hashed: changes when a source is edited."""
    doc = []
    for path in _item_files(root, item):
        try:
            st = path.stat()
            doc.append((path.relative_to(root).as_posix(), st.st_size, st.st_mtime_ns))
        except (OSError, ValueError):
            doc.append((str(path), -1, -1))
    return hashlib.sha256(json.dumps(doc).encode()).hexdigest()[:16]


def _changed_sources(root: Path, items: list[SourceItem], stamps: dict[str, str]) -> set[str]:
    by_name = {it.name: it for it in items}
    return {name for name, stamp in stamps.items() if name not in by_name or source_stamp(root, by_name[name]) != stamp}


def outside_links(root: Path, item: SourceItem) -> list[tuple[Path, Path]]:
    """(path, target) of the files of ``item`` that resolve outside the source tree ``root`` (through a symlink)."""
    base = root.resolve()
    found = []
    for path in [root / rel for rel in item.paths] + _item_files(root, item):
        target = path.resolve()
        if target != base and base not in target.parents:
            found.append((path, target))
    return found


def _size_on_disk(path: Path) -> int:
    """Bytes of a source file, or of the files of a source folder (BIWI frame folders)."""
    if path.is_file():
        return path.stat().st_size
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file()) if path.is_dir() else 0


EXECUTORS = ("local", "processes", "dask")


def resolve_executor(executor: str | None, workers: int, scheduler: str | None) -> str:
    """The executor to run (``None``: ``local`` for one worker, ``processes`` for more); ConfigError on a bad combination."""
    if workers < 1:
        raise ConfigError(f"--workers {workers}: must be at least 1")
    if executor is None:
        executor = "dask" if scheduler else ("processes" if workers > 1 else "local")
    if executor not in EXECUTORS:
        raise ConfigError(f"--executor {executor!r}: expected one of {', '.join(EXECUTORS)}")
    if executor == "local" and workers > 1:
        raise ConfigError(f"--workers {workers} with --executor local: local runs in this process (use processes or dask)")
    if scheduler and executor != "dask":
        raise ConfigError(f"--scheduler {scheduler}: only --executor dask uses a scheduler")
    if scheduler and workers > 1:
        raise ConfigError(f"--workers {workers} with --scheduler: the cluster at {scheduler} brings its own workers")
    return executor


def local_path(where: str | Path, option: str) -> Path:
    """A path, or a ``file://`` URL (a filesystem every Dask worker mounts at the same place), as a Path."""
    text = str(where)
    if "://" not in text:
        return Path(where)
    from urllib.parse import unquote, urlparse

    url = urlparse(text)
    if url.scheme != "file" or url.netloc not in ("", "localhost"):
        raise ConfigError(f"{option} {text}: ingest reads sources and writes stores on a filesystem every worker mounts "
                          "(a path or a file:// URL); object-store URLs are not supported")
    return Path(unquote(url.path))


def _resume_key(format_name: str, root: Path, options: dict[str, Any], regions: Path | None, name: str, max_mismatch: float) -> str:
    doc = {"format": format_name, "root": str(root.resolve()), "options": {k: str(v) for k, v in sorted(options.items())}, "regions": str(regions), "name": name,
           "max_mismatch": max_mismatch, "alignment_rule": ALIGNMENT_RULE}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def ingest(
    format_name: str,
    source: str | Path,
    store: str | Path,
    *,
    name: str | None = None,
    options: dict[str, Any] | None = None,
    regions: str | Path | None = None,
    workers: int = 1,
    executor: str | None = None,
    scheduler: str | None = None,
    skip_bad: bool = False,
    strict: bool = False,
    overwrite: bool = False,
    max_mismatch: float = DEFAULT_MAX_MISMATCH,
    follow_symlinks: bool = False,
    command: str | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> IngestReport:
    """Convert the source tree ``source`` of ``format_name`` into dataset ``name`` of ``store``.

    ``executor``: ``local`` (this process), ``processes`` (a pool of ``workers`` reader processes; the
    default when ``workers`` > 1) or ``dask`` (dask.distributed tasks on a ``LocalCluster`` of ``workers``
    processes, or on the cluster at ``scheduler``; each worker writes the whole chunks of the sequences
    it loads, this process the chunks shared by neighbours, the tables, statistics and checksums).
    Every executor writes the same bytes.

    Raises FormatError (naming the file) on bad input unless ``skip_bad``; nothing is committed to the
    store unless the whole ingest succeeds. Re-running an interrupted ingest resumes it. Every warning
    (a file of the tree the reader does not read, audio trimmed to the frames, filled frames) names its
    file; with ``strict`` each is a FormatError instead.
    """
    executor = resolve_executor(executor, workers, scheduler)
    source, store = local_path(source, "source"), local_path(store, "--out")
    if not source.exists():
        raise SourceNotFoundError(f"{source}: source folder not found")
    if not 0.0 <= float(max_mismatch) <= 3600.0:  # NaN fails too: a NaN tolerance would switch the check off
        raise ConfigError(f"max_mismatch must be a number of seconds from 0 to 3600, got {max_mismatch}")
    options = dict(options or {})
    reader = get_reader(format_name)(source, **options)
    name = name or format_name
    desc = reader.describe()
    if regions is not None:
        from fdtools.formats.regions import load_regions

        if desc.kind != "vertex":
            raise FormatError(regions, "--regions applies to vertex datasets; rig datasets carry channel groups")
        desc.regions.update(load_regions(Path(regions), int(desc.n_vertices)))
    check_description(desc, str(source))
    checks = DatasetChecks.of(desc, source, follow_symlinks)
    items = reader.items()
    if not items:
        raise SourceNotFoundError(f"{source}: no {format_name} sequences found")
    report = IngestReport(store=str(store), dataset=name, format=format_name)

    def warn(path: object, problem: str) -> None:
        if strict:
            raise FormatError(path, f"{problem} (--strict)")
        report.warnings.append(f"{path}: {problem}")
        warnings.warn(f"{path}: {problem}", FdtoolsDataWarning, stacklevel=3)

    for path, problem in reader.reported.items():  # files of the tree that will not make it whole into the store
        warn(path, problem)
    provenance = {
        "command": command or " ".join(sys.argv),
        "source_root": str(source.resolve()),
        "source_format": format_name,
        "options": {k: str(v) for k, v in options.items()},
        "regions": str(regions) if regions else None,
        "alignment": {"rule": ALIGNMENT_RULE, "max_mismatch_s": max_mismatch},
    }
    key = _resume_key(format_name, source, options, Path(regions) if regions else None, name, max_mismatch)
    started = time.monotonic()
    writer = DatasetWriter(store, name, desc, provenance=provenance, resume_key=key, overwrite=overwrite)
    if writer.resumed_from:  # sources changed since the interruption: redo what they fed
        changed = _changed_sources(source, items, writer.source_stamps)
        written_changed = changed & {r["name"] for r in writer.rows}
        if written_changed:  # statistics are cumulative, so written data cannot be taken back one sequence at a time
            writer.close()
            report.warnings.append(f"{source}: source of {', '.join(sorted(written_changed)[:5])} changed since the interrupted ingest; restarted")
            writer = DatasetWriter(store, name, desc, provenance=provenance, resume_key=key, overwrite=overwrite, restart=True)
        elif changed:
            writer.forget_skipped(changed)
    done = writer.done_names
    report.resumed_from = writer.resumed_from
    todo = [it for it in items if it.name not in done]
    total, completed = len(items), len(items) - len(todo)
    if on_progress:
        on_progress(completed, total)

    def handle(item: SourceItem, result: LoadedSequence | FormatError) -> None:
        nonlocal completed
        stamp = source_stamp(source, item)
        if isinstance(result, FormatError):
            if not skip_bad:
                raise result
            writer.skip(item.name, result.path, result.problem, source_stamp=stamp)
        else:
            for message in (result.warning, result.fill_warning):
                if message:
                    path, _, problem = message.partition(": ")
                    warn(path, problem)
            if isinstance(result, WrittenSequence):
                report.n_filled_frames += result.filled
                writer.add_regions(result.sequence, result.plans, result.regions, filled=result.filled, stats=result.stats, source_stamp=stamp)
            else:
                if result.sequence.valid is not None:
                    report.n_filled_frames += int(len(result.sequence.valid) - np.count_nonzero(result.sequence.valid))
                writer.add(result.sequence, stats=result.stats, source_stamp=stamp)
        report.source_bytes += sum(_size_on_disk(source / p) for p in item.paths)
        completed += 1
        if on_progress:
            on_progress(completed, total)

    try:
        if executor == "dask":
            _dask_ingest(reader, todo, max_mismatch, checks, writer, handle, workers=workers, scheduler=scheduler)
        elif executor == "processes":
            _parallel_load(reader, todo, workers, max_mismatch, checks, handle)
        else:
            for item in todo:
                handle(item, _load(reader, item, max_mismatch, checks))
        writer.provenance["warnings"] = report.warnings
        writer.commit()
    except BaseException:
        writer.close()  # what was completely written survives for a resumed run
        raise
    report.n_sequences = len(writer.rows)
    report.n_frames = sum(r["frame_count"] for r in writer.rows)
    report.n_samples = sum(r["audio_count"] for r in writer.rows)
    report.skipped = list(writer.skipped)
    for row in writer.rows:
        notes = row.get("notes") if isinstance(row.get("notes"), dict) else {}
        kind = notes.get("alignment", "none")
        report.alignment[kind] = report.alignment.get(kind, 0) + 1
        report.padded_samples += int(notes.get("padded_samples", 0))
        report.trimmed_frames += int(notes.get("trimmed_frames", 0))
    report.seconds = time.monotonic() - started
    return report
