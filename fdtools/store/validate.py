"""``fdtools validate``: check a store completely and list every problem found.

Checks, per dataset: metadata against the JSON Schemas; array shapes; the sequence table (column
lengths, offsets contiguous, monotone and in range); audio length consistent with the frame count;
no NaN/Inf in frames, audio, templates or stats (streamed chunk by chunk); templates for every
subject; faces and region indices in range; splits naming existing sequences. Debris of an
interrupted write (a ``.partial`` sibling) is reported, never taken for a complete dataset.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import zarr

from fdtools._resources import validate_against
from fdtools.errors import StoreError
from fdtools.store import layout as L

# Audio may differ from frames by this much (one frame plus resampler rounding) after alignment.
AUDIO_TOLERANCE_FRAMES = 1.0


def _stream_finite(array: zarr.Array, what: str, problems: list[str], block_rows: int | None = None) -> None:
    n = array.shape[0]
    row_bytes = array.dtype.itemsize * int(np.prod(array.shape[1:], dtype=np.int64))
    rows = block_rows or array.chunks[0] * max(1, (16 << 20) // (row_bytes * array.chunks[0]))  # ~16 MiB blocks
    for start in range(0, n, rows):
        block = array[start:start + rows]
        if not np.isfinite(block).all():
            bad = np.argwhere(~np.isfinite(block.reshape(len(block), -1)).all(axis=1))[:, 0]
            problems.append(f"{what}: NaN/Inf values (first at row {start + int(bad[0])})")
            return


def validate_store(path: str | Path) -> list[str]:
    """Return every problem found in the store at ``path`` (an empty list means valid)."""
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
        partials = sorted(p.name for p in path.parent.glob(f".{path.name}.*.partial")) if path.parent.exists() else []
        if not path.exists():
            hint = f"; an interrupted write left {', '.join(partials)} (re-run the ingest to resume)" if partials else ""
            return [f"{path}: store not found{hint}"]
        if path.suffix == ".zip":
            zstore = zarr.storage.ZipStore(str(path), mode="r")
        else:
            if not (path / "zarr.json").is_file():
                return [f"{path}: not a zarr store (no zarr.json)"]
            zstore = zarr.storage.LocalStore(str(path), read_only=True)
    try:
        root = zarr.open_group(zstore, mode="r", zarr_format=3)
    except Exception as err:
        return [f"{path}: cannot open as a zarr v3 group ({err})"]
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
            problems += [f"{name}: {p}" for p in _validate_dataset(root[name])]
        except Exception as err:  # a broken array must not hide the other problems
            problems.append(f"{name}: unreadable ({type(err).__name__}: {err})")
    if isinstance(zstore, zarr.storage.ZipStore):
        zstore.close()
    return problems


def _validate_dataset(group: zarr.Group) -> list[str]:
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

    # data values
    _stream_finite(frames, "frames", problems)
    if n_samples:
        _stream_finite(audio, "audio", problems, block_rows=audio.chunks[0] * 16)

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
