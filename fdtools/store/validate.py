"""``fdtools validate``: check a store completely and list every problem found.

Checks, per dataset: metadata against the JSON Schemas; array shapes; the sequence table (column
lengths, offsets contiguous, monotone and in range); audio length consistent with the frame count;
every chunk of frames, audio, timestamps and the validity mask present, of the right size and
matching its stored CRC-32C (:mod:`fdtools.store.checksums`), damaged chunks reported with the
sequences they hold; no NaN/Inf in frames, audio, templates or stats; the validity mask agreeing
with the sequence notes; templates for every subject; faces and region indices in range; splits
naming existing sequences. Debris of an interrupted write (a ``.partial`` sibling) is reported,
never taken for a complete dataset.

The bulk arrays are streamed once, chunk-aligned (~16 MiB at a time); ``quick=True`` skips that read
and checks only presence and sizes of the chunk files. Work is bounded by the store's real size: an
array whose metadata declares far more chunks than exist is reported, not read, and no array is
read whose declared size is far beyond the bytes that hold it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import zarr

from zarr.core.sync import sync

from fdtools._resources import validate_against
from fdtools.errors import StoreError
from fdtools.untrusted.archives import zip_problems
from fdtools.untrusted.references import links_leading_out
from fdtools.store import layout as L
from fdtools.store._json import read_json
from fdtools.store._lock import writer_lock_held
from fdtools.store._chunkfiles import ChunkFiles
from fdtools.store.checksums import fill_crc, rows_crc

# Audio may differ from frames by this much (one frame plus resampler rounding) after alignment.
AUDIO_TOLERANCE_FRAMES = 1.0


BLOCK_BYTES = 16 << 20
MAX_LISTED = 20  # damaged chunks listed one by one; the damaged sequences are always all named
# An array may declare this many more chunks than exist (zarr skips chunks holding only the fill
# value) before its metadata is taken for corrupt and the array is not read.
SPARSE_FACTOR, SPARSE_SLACK = 4, 1024


def _list_keys(array: zarr.Array, prefix: str) -> list[str]:
    async def collect() -> list[str]:
        return [key async for key in array.store.list_prefix(prefix)]

    return sync(collect())


def _chunk_indices(array: zarr.Array) -> dict[int, str] | None:
    """Index along axis 0 -> store key of every chunk that exists (None when the key layout is not ours)."""
    encoding = array.metadata.chunk_key_encoding
    if type(encoding).__name__ != "DefaultChunkKeyEncoding" or getattr(encoding, "separator", None) != "/":
        return None
    prefix = f"{array.path}/c/"
    found: dict[int, str] = {}
    for key in _list_keys(array, prefix):
        head = key[len(prefix):].split("/")[0]
        if head.isdigit():
            found[int(head)] = key
    return found


# A small array may declare at most this many times the bytes that hold it (compression of a sequence
# table is far below that), plus a floor for tiny arrays.
INFLATION_FACTOR, INFLATION_FLOOR = 256, 1 << 20


def stored_bytes(array: zarr.Array) -> int:
    """Bytes of the chunk files of ``array`` as stored (compressed), listed from the store itself."""
    async def total() -> int:
        keys = [key async for key in array.store.list_prefix(f"{array.path}/c/")]
        sizes = [await array.store.getsize(key) for key in keys]
        return int(sum(sizes))

    return sync(total())


def declared_size_problem(array: zarr.Array) -> str | None:
    """A message when ``array``'s metadata declares far more data than its stored bytes can hold
    (reading it would allocate that much: a hostile or corrupt zarr.json)."""
    declared = int(np.prod(array.shape, dtype=np.float64)) * array.dtype.itemsize if array.dtype.kind not in "OTU" else int(np.prod(array.shape, dtype=np.float64)) * 8
    if declared <= INFLATION_FLOOR:
        return None
    stored = stored_bytes(array)
    if declared > INFLATION_FACTOR * stored + INFLATION_FLOOR:
        return f"metadata declares shape {tuple(array.shape)} ({declared} bytes) but only {stored} bytes are stored; not read"
    return None


def _owners(offsets: np.ndarray | None, counts: np.ndarray | None, names: list[str], start: int, stop: int) -> list[str]:
    """Names of the sequences whose rows overlap [start, stop)."""
    if offsets is None or counts is None or not len(names):
        return []
    first = max(0, int(np.searchsorted(offsets, start, side="right")) - 1)
    last = int(np.searchsorted(offsets, stop, side="left"))
    return [names[i] for i in range(first, min(last, len(names))) if counts[i] > 0 and offsets[i] < stop and offsets[i] + counts[i] > start]


def check_chunks(group: zarr.Group, name: str, problems: list[str], *, offsets: np.ndarray | None, counts: np.ndarray | None,
                 names: list[str], finite: bool, quick: bool = False) -> set[str]:
    """Verify every chunk of bulk array ``name``; returns the names of the sequences it found damaged."""
    array = group[name]
    n, chunk_rows = int(array.shape[0]), int(array.chunks[0])
    declared = -(-n // chunk_rows)
    present = _chunk_indices(array)
    if present is not None and declared > SPARSE_FACTOR * len(present) + SPARSE_SLACK:
        problems.append(f"{name}: metadata declares {n} rows ({declared} chunks) but only {len(present)} chunk files exist; corrupt metadata or lost data, not read")
        return set(names)
    expected: np.ndarray | None = None
    sums = group[L.CHECKSUMS] if L.CHECKSUMS in group else None
    if sums is None or name not in sums:
        problems.append(f"{name}: no checksums stored ({L.CHECKSUMS}/{name}); lost or altered chunks cannot be detected")
    elif sums[name].shape != (declared,):
        problems.append(f"{name}: {sums[name].shape[0]} checksums stored for {declared} chunks")
    else:
        expected = sums[name][:]
    row_shape = tuple(array.shape[1:])
    row_items = int(np.prod(row_shape, dtype=np.int64))
    damaged: dict[int, str] = {}

    def rows_of(index: int) -> int:
        return min(n, (index + 1) * chunk_rows) - index * chunk_rows

    if present is not None:
        for index in range(declared):
            if index not in present and (expected is None or expected[index] != fill_crc(rows_of(index), row_shape, array.dtype, array.fill_value)):
                damaged[index] = "chunk file missing"
        raw = ChunkFiles.for_array(array)
        if raw is not None:  # uncompressed chunk files are exactly one full chunk of raw bytes
            full = chunk_rows * row_items * array.dtype.itemsize
            for index in range(declared):
                if index in present and index not in damaged:
                    size = raw.chunk_size(index)
                    if size != full:
                        damaged[index] = f"chunk file has {size} bytes, expected {full}"
    first_nonfinite: int | None = None
    if not quick:
        row_bytes = max(1, row_items * array.dtype.itemsize)
        per_block = max(1, BLOCK_BYTES // (row_bytes * chunk_rows))
        for first in range(0, declared, per_block):
            chunk_ids = range(first, min(declared, first + per_block))
            try:
                block = array[first * chunk_rows:min(n, (chunk_ids[-1] + 1) * chunk_rows)]
            except Exception:
                block = None  # find the unreadable chunk(s) one by one
            for index in chunk_ids:
                lo = (index - first) * chunk_rows
                if block is not None:
                    rows = block[lo:lo + rows_of(index)]
                else:
                    try:
                        rows = array[index * chunk_rows:index * chunk_rows + rows_of(index)]
                    except Exception as err:
                        damaged.setdefault(index, f"unreadable ({type(err).__name__})")
                        continue
                if expected is not None and index not in damaged and rows_crc(rows) != int(expected[index]):
                    damaged[index] = "checksum mismatch"
                if finite and first_nonfinite is None and not np.isfinite(rows).all():
                    bad = np.argwhere(~np.isfinite(rows.reshape(len(rows), -1)).all(axis=1))[:, 0]
                    first_nonfinite = index * chunk_rows + int(bad[0])
    if first_nonfinite is not None:
        problems.append(f"{name}: NaN/Inf values (first at row {first_nonfinite})")
    lost: set[str] = set()
    for count, index in enumerate(sorted(damaged)):
        start, stop = index * chunk_rows, index * chunk_rows + rows_of(index)
        owners = _owners(offsets, counts, names, start, stop)
        lost.update(owners)
        if count < MAX_LISTED:
            problems.append(f"{name}: chunk {index} (rows {start}..{stop - 1}) {damaged[index]}; holds {', '.join(owners[:10]) or 'no sequence'}")
    if len(damaged) > MAX_LISTED:
        problems.append(f"{name}: {len(damaged) - MAX_LISTED} more damaged chunk(s)")
    if lost:
        problems.append(f"{name}: damaged sequences: {', '.join(sorted(lost))}")
    return lost


def writes_left_behind(store: Path) -> list[str]:
    """Names of the partial datasets beside ``store`` that no live writer holds (debris of an interrupted write)."""
    if not store.parent.exists():
        return []
    return sorted(p.name for p in store.parent.glob(f".{store.name}.*.partial") if not writer_lock_held(p))


def writes_in_progress(store: str | Path) -> list[str]:
    """Names of the partial datasets beside ``store`` a live writer is writing right now (not a problem)."""
    store = Path(store)
    if not store.parent.exists():
        return []
    return sorted(p.name for p in store.parent.glob(f".{store.name}.*.partial") if writer_lock_held(p))


def _corrupt_metadata(store: Path) -> list[str]:
    """A problem naming each ``zarr.json`` of a directory store that is not a readable JSON object."""
    problems = []
    for meta in sorted(store.rglob("zarr.json")):
        try:
            read_json(meta)
        except StoreError as err:
            problems.append(str(err))
    return problems


def validate_store(path: str | Path, *, quick: bool = False) -> list[str]:
    """Return every problem found in the store at ``path`` (an empty list means valid).

    ``quick``: check chunk presence and sizes but do not read the bulk data (no checksum or NaN check).
    """
    from fdtools.store.reader import _remote_store, is_url

    problems: list[str] = []
    partials: list[str] = []
    if is_url(path):  # a published store: read-only, no partial writes to look for
        path = str(path).rstrip("/")
        try:
            zstore: Any = _remote_store(path)
        except StoreError as err:
            return [str(err)]
    else:
        path = Path(path)
        partials = writes_left_behind(path)
        if not path.exists():
            hint = f"; an interrupted write left {', '.join(partials)} (re-run the ingest to resume)" if partials else ""
            return [f"{path}: store not found{hint}"]
        if path.suffix == ".zip":
            unsafe = zip_problems(path)
            if unsafe:  # nothing of an unsafe zip is read
                return unsafe
            zstore = zarr.storage.ZipStore(str(path), mode="r")
        else:
            if not (path / "zarr.json").is_file():
                return [f"{path}: not a zarr store (no zarr.json)"]
            unsafe = [f"{link}: a symlink leading out of the store" for link in links_leading_out(path, limit=20)]
            unsafe += _corrupt_metadata(path)
            if unsafe:  # zarr would read through them (or fail on them without naming the file)
                return unsafe
            zstore = zarr.storage.LocalStore(str(path), read_only=True)
    try:
        root = zarr.open_group(zstore, mode="r", zarr_format=3)
    except Exception as err:
        return [f"{path / 'zarr.json'}: cannot open as a zarr v3 group ({err})"]
    attrs = dict(root.attrs.get(L.ATTRS_KEY, {}))
    problems += [f"root: {p}" for p in validate_against("store-v1", attrs)]
    if problems and attrs.get("format") != L.FORMAT_NAME:
        return problems
    for partial in partials:
        problems.append(f"incomplete write left behind: {path.parent / partial} (re-run the ingest to resume, or delete it)")
    listed = list(attrs.get("datasets", []))
    present = {name for name, node in root.members() if isinstance(node, zarr.Group)}
    for extra in sorted(present - set(listed)):
        problems.append(f"{extra}: group not listed in the root metadata (debris of an interrupted commit?)")
    for name in listed:
        if name not in present:
            problems.append(f"{name}: listed in the root metadata but missing")
            continue
        try:
            problems += [f"{name}: {p}" for p in _validate_dataset(root[name], quick=quick)]
        except Exception as err:  # a broken array must not hide the other problems
            problems.append(f"{name}: unreadable ({type(err).__name__}: {err})")
    if isinstance(zstore, zarr.storage.ZipStore):
        zstore.close()
    return problems


def _validate_dataset(group: zarr.Group, quick: bool = False) -> list[str]:
    problems: list[str] = []
    attrs = dict(group.attrs.get(L.ATTRS_KEY, {}))
    problems += validate_against("dataset-v1", attrs)
    if attrs.get("format") != L.DATASET_FORMAT_NAME:
        return problems
    members = dict(group.members())
    for required in (L.FRAMES, L.AUDIO, L.TIMESTAMPS, L.SEQUENCES):
        if required not in members:
            problems.append(f"missing {required}")
    if problems and any(r not in members for r in (L.FRAMES, L.SEQUENCES)):
        return problems
    n_channels = attrs.get("n_channels")
    frames, audio = group[L.FRAMES], group[L.AUDIO]
    n_frames, n_samples = frames.shape[0], audio.shape[0] if L.AUDIO in members else 0
    if frames.ndim != 2 or frames.shape[1] != n_channels:
        problems.append(f"frames: shape {frames.shape}, expected (N, {n_channels})")
    if frames.dtype != np.float32:
        problems.append(f"frames: dtype {frames.dtype}, expected float32")
    if n_frames != attrs.get("n_frames"):
        problems.append(f"frames: {n_frames} rows but metadata says {attrs.get('n_frames')}")
    if L.TIMESTAMPS in members and group[L.TIMESTAMPS].shape != (n_frames,):
        problems.append(f"timestamps: shape {group[L.TIMESTAMPS].shape}, expected ({n_frames},)")
    if attrs.get("kind") == "rig" and len(attrs.get("channel_names", [])) != n_channels:
        problems.append(f"channel_names: {len(attrs.get('channel_names', []))} names for {n_channels} channels")
    if attrs.get("kind") == "vertex" and attrs.get("n_vertices") and 3 * attrs["n_vertices"] != n_channels:
        problems.append(f"n_channels {n_channels} is not 3 x n_vertices ({attrs['n_vertices']})")

    # sequence table
    seqs = group[L.SEQUENCES]
    cols: dict[str, np.ndarray] = {}
    for col in L.TABLE_COLUMNS:
        if col not in dict(seqs.members()):
            problems.append(f"sequences: missing column {col}")
        elif (inflated := declared_size_problem(seqs[col])) is not None:
            problems.append(f"sequences/{col}: {inflated}")
        else:
            cols[col] = seqs[col][:]
    lengths = {c: len(v) for c, v in cols.items()}
    if len(set(lengths.values())) > 1:
        problems.append(f"sequences: columns differ in length {lengths}")
        return problems
    n_seq = next(iter(lengths.values()), 0)
    if n_seq != attrs.get("n_sequences"):
        problems.append(f"sequences: {n_seq} rows but metadata says {attrs.get('n_sequences')}")
    names = [str(n) for n in cols.get("name", [])]
    if len(set(names)) != len(names):
        problems.append("sequences: duplicate names")
    for kind, total in (("frame", n_frames), ("audio", n_samples)):
        off, cnt = cols.get(f"{kind}_offset"), cols.get(f"{kind}_count")
        if off is None or cnt is None or not n_seq:
            continue
        if (cnt < 0).any() or (kind == "frame" and (cnt <= 0).any()):
            problems.append(f"sequences: {kind}_count has non-positive values")
        if off[0] != 0 or (np.diff(off) < 0).any():
            problems.append(f"sequences: {kind}_offset is not monotone from 0")
        expected = np.concatenate([[0], np.cumsum(cnt)[:-1]])
        gaps = np.nonzero(off != expected)[0]
        if len(gaps):
            problems.append(f"sequences: {kind}_offset of {names[gaps[0]]} is {off[gaps[0]]}, expected {expected[gaps[0]]} (offsets must be contiguous)")
        if off[-1] + cnt[-1] != total:
            problems.append(f"sequences: {kind} ranges end at {off[-1] + cnt[-1]} but the {kind} array has {total}")
    if n_seq and "fps" in cols and "audio_count" in cols and "frame_count" in cols:
        fps = cols["fps"]
        if (fps <= 0).any() or not np.isfinite(fps).all():
            problems.append("sequences: non-positive fps")
        else:
            with_audio = cols["audio_count"] > 0
            expected = cols["frame_count"] * L.AUDIO_SAMPLE_RATE / fps
            off_by = np.abs(cols["audio_count"] - expected) / (L.AUDIO_SAMPLE_RATE / fps)
            for i in np.nonzero(with_audio & (off_by > AUDIO_TOLERANCE_FRAMES))[0][:10]:
                problems.append(f"{names[i]}: {cols['audio_count'][i]} audio samples for {cols['frame_count'][i]} frames at {fps[i]} fps")
    for col in L.JSON_COLUMNS:
        for i, value in enumerate(cols.get(col, [])):
            try:
                json.loads(value)
            except ValueError:
                problems.append(f"{names[i]}: {col} is not valid JSON")
                break

    # every chunk of the bulk arrays: present, sized, matching its checksum; values finite
    ranges = {kind: (cols.get(f"{kind}_offset"), cols.get(f"{kind}_count")) for kind in ("frame", "audio")}
    for array_name in L.CHECKSUMMED:
        if array_name not in members:
            if array_name == L.VALID:
                problems.append(f"missing {L.VALID}")
            continue
        offsets, counts = ranges["audio" if array_name == L.AUDIO else "frame"]
        check_chunks(group, array_name, problems, offsets=offsets, counts=counts, names=names,
                     finite=array_name in (L.FRAMES, L.AUDIO), quick=quick)
    if L.VALID in members and not quick:
        _check_valid_mask(group[L.VALID], cols, names, n_frames, problems)

    # templates, topology, regions
    if attrs.get("kind") == "vertex":
        n_vertices = attrs.get("n_vertices") or 0
        subjects = attrs.get("template_subjects", [])
        if L.TEMPLATES not in members:
            problems.append("missing templates")
        else:
            tmpl = group[L.TEMPLATES]
            if tmpl.shape != (len(subjects), n_vertices, 3):
                problems.append(f"templates: shape {tmpl.shape}, expected ({len(subjects)}, {n_vertices}, 3)")
            elif not np.isfinite(tmpl[:]).all():
                problems.append("templates: NaN/Inf values")
        for subject in sorted(set(str(s) for s in cols.get("subject", [])) - set(subjects)):
            problems.append(f"templates: no template for subject {subject}")
        if L.FACES in members:
            faces = group[L.FACES][:]
            if faces.ndim != 2 or faces.shape[1] != 3:
                problems.append(f"faces: shape {faces.shape}, expected (F, 3)")
            elif len(faces) and (faces.min() < 0 or faces.max() >= n_vertices):
                problems.append(f"faces: indices outside 0..{n_vertices - 1}")
        region_meta = attrs.get("regions", {})
        region_group = dict(group[L.REGIONS].members()) if L.REGIONS in members else {}
        for rname, meta in region_meta.items():
            if rname not in region_group:
                problems.append(f"regions: {rname} listed but missing")
                continue
            idx = group[L.REGIONS][rname][:]
            if len(idx) != meta.get("count"):
                problems.append(f"regions: {rname} has {len(idx)} indices, metadata says {meta.get('count')}")
            if len(idx) and (idx.min() < 0 or idx.max() >= n_vertices):
                problems.append(f"regions: {rname} has indices outside 0..{n_vertices - 1}")
            if len(np.unique(idx)) != len(idx):
                problems.append(f"regions: {rname} has duplicate indices")
    else:
        channel_names = set(attrs.get("channel_names", []))
        for gname, members_ in attrs.get("channel_groups", {}).items():
            missing = sorted(set(members_) - channel_names)
            if missing:
                problems.append(f"channel_groups: {gname} names unknown channels {missing[:5]}")

    for stats_group in (L.STATS, L.STATS_DISPLACEMENT):
        if stats_group not in members:
            if stats_group == L.STATS or attrs.get("kind") == "vertex":
                problems.append(f"missing {stats_group}")
            continue
        for sname in L.STAT_NAMES:
            try:
                values = group[stats_group][sname][:]
            except KeyError:
                problems.append(f"{stats_group}: missing {sname}")
                continue
            if values.shape != (n_channels,):
                problems.append(f"{stats_group}/{sname}: shape {values.shape}, expected ({n_channels},)")
            elif not np.isfinite(values).all():
                problems.append(f"{stats_group}/{sname}: NaN/Inf values")

    # splits name existing sequences
    known = set(names)
    for scheme, info in attrs.get("splits", {}).items():
        for split, members_ in info.get("splits", {}).items():
            unknown = sorted({m.split("@")[0] for m in members_} - known)
            if unknown:
                problems.append(f"splits: {scheme}/{split} names unknown sequences {unknown[:5]}")
            if not members_:
                problems.append(f"splits: {scheme}/{split} is empty")
    return problems


def _check_valid_mask(valid: zarr.Array, cols: dict[str, np.ndarray], names: list[str], n_frames: int, problems: list[str]) -> None:
    """The mask has one 0/1 entry per frame, and each sequence's filled count matches its notes."""
    if valid.shape != (n_frames,):
        problems.append(f"{L.VALID}: shape {valid.shape}, expected ({n_frames},)")
        return
    offsets, counts, notes = cols.get("frame_offset"), cols.get("frame_count"), cols.get("notes")
    if offsets is None or counts is None or notes is None:
        return
    if valid.nbytes > 64 * BLOCK_BYTES:
        return  # only reachable with corrupt metadata, which check_chunks reported
    whole = valid[:]
    for i, name in enumerate(names):
        mask = whole[int(offsets[i]):int(offsets[i]) + int(counts[i])]
        if mask.size and mask.max(initial=0) > 1:
            problems.append(f"{name}: {L.VALID} holds values other than 0 and 1")
            continue
        try:
            claimed = int(json.loads(notes[i]).get("filled_frames", 0))
        except (ValueError, AttributeError, TypeError):
            continue
        filled = int(mask.size - int(mask.sum()))
        if filled != claimed:
            problems.append(f"{name}: {filled} frame(s) marked filled in {L.VALID} but the notes say {claimed}")
