"""Read access to a store: :class:`Store` -> :class:`Dataset` -> :class:`Sequence`.

Everything is lazy: opening reads only metadata and the (small) sequence table; frames and audio are
read per sequence or per window, touching only the chunks they need. A store opened in mode ``"r+"``
may also record splits and cached features (both written atomically).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import uuid
from functools import cached_property
from pathlib import Path
from typing import Any, Iterable, Iterator, Literal

import numpy as np
import zarr

from fdtools.errors import StaleStoreError, StoreError, StoreVersionError
from fdtools.untrusted.archives import zip_problems
from fdtools.untrusted.references import links_leading_out
from fdtools.store import layout as L
from fdtools.store._json import to_jsonable, update_zarr_attrs
from fdtools.store._lock import metadata_lock
from fdtools.store.consolidate import refresh_consolidated
from fdtools.store._chunkfiles import ChunkFiles
from fdtools.store.writer import now_iso

Mode = Literal["r", "r+"]
READ_CONCURRENCY = 64  # chunks fetched in parallel for one read


def open_store(path: str | Path, mode: Mode = "r") -> "Store":
    """Open an fdtools store: a directory, a ``.zip`` made by ``fdtools pack``, or an fsspec URL
    (``https://``, ``s3://``, ``gs://``, ``hf://``, ...); zips and URLs are read-only."""
    return Store(path, mode=mode)


_URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*(::|://)")


def is_url(path: str | Path) -> bool:
    """True for an fsspec URL (``https://host/store.zarr``, ``s3://bucket/store.zarr``); not ``file://``."""
    text = str(path) if isinstance(path, str) else ""
    return bool(_URL.match(text)) and not text.startswith("file://")


def _remote_store(url: str) -> Any:
    """zarr's fsspec store for ``url`` (read-only), or a StoreError naming what to install."""
    try:
        return zarr.storage.FsspecStore.from_url(url, read_only=True)
    except ImportError as err:
        raise StoreError(f"{url}: reading a store from a URL needs fsspec and the package for its protocol "
                         f"({err.name or err}): pip install 'fdtools[remote]' (s3fs, gcsfs or huggingface_hub for those)") from None
    except (ValueError, OSError) as err:
        raise StoreError(f"{url}: cannot open ({type(err).__name__}: {err})") from err


def _check_version(where: str, attrs: dict[str, Any], expected_format: str) -> None:
    if attrs.get("format") != expected_format:
        raise StoreError(f"{where}: not an fdtools store (attributes['fdtools']['format'] is {attrs.get('format')!r})")
    version = attrs.get("version")
    if version != L.FORMAT_VERSION:
        direction = "newer" if isinstance(version, int) and version > L.FORMAT_VERSION else "older"
        raise StoreVersionError(f"{where}: store format version {version} is {direction} than this fdtools reads ({L.FORMAT_VERSION})")


class Store:
    """A store holding one or more datasets."""

    def __init__(self, path: str | Path, mode: Mode = "r") -> None:
        self.is_remote = is_url(path)
        # a URL stays a string (Path would fold its '//'); local stores are Paths
        self.path: Any = str(path).rstrip("/") if self.is_remote else Path(path)
        self.mode = mode
        if mode not in ("r", "r+"):
            raise StoreError(f"mode must be 'r' or 'r+', got {mode!r}")
        self.is_zip = not self.is_remote and self.path.suffix == ".zip"
        if self.is_remote:
            if mode != "r":
                raise StoreError(f"{self.path}: a store opened from a URL is read-only (write to a local copy)")
            self._zstore: Any = _remote_store(self.path)
        elif not self.path.exists():
            raise StoreError(f"{self.path}: store not found")
        elif self.is_zip:
            if mode != "r":
                raise StoreError(f"{self.path}: a packed store is read-only")
            problems = zip_problems(self.path)
            if problems:  # checked before zarr reads a member
                raise StoreError(problems[0] + (f" (and {len(problems) - 1} more problem(s); see fdtools validate)" if len(problems) > 1 else ""))
            self._zstore = zarr.storage.ZipStore(str(self.path), mode="r")
        else:
            if not (self.path / "zarr.json").is_file():
                raise StoreError(f"{self.path}: not a zarr store (no zarr.json)")
            outside = links_leading_out(self.path)
            if outside:  # a store never reads (nor the viewer serves) a file from elsewhere on disk
                raise StoreError(f"{outside[0]}: a symlink leading out of the store (stores hold their own files; copy it in)")
            self._zstore = zarr.storage.LocalStore(str(self.path), read_only=(mode == "r"))
        try:
            # local readers read each node's own metadata (always current); a URL uses the consolidated
            # copy when the publisher made one (one request instead of one per node)
            self.root = zarr.open_group(self._zstore, mode="r" if mode == "r" else "r+", zarr_format=3,
                                        use_consolidated=None if self.is_remote else False)
        except Exception as err:
            raise StoreError(f"{self.path}/zarr.json: cannot open as a zarr v3 group ({err})") from err
        self.attrs: dict[str, Any] = dict(self.root.attrs.get(L.ATTRS_KEY, {}))
        _check_version(str(self.path), self.attrs, L.FORMAT_NAME)
        self._datasets: dict[str, Dataset] = {}

    @property
    def datasets(self) -> list[str]:
        return list(self.attrs.get("datasets", []))

    def __getitem__(self, name: str) -> "Dataset":
        if name not in self.datasets:
            raise StoreError(f"{self.path}: no dataset {name!r} (datasets: {', '.join(self.datasets) or 'none'})")
        if name not in self._datasets:
            self._datasets[name] = Dataset(self, name)
        return self._datasets[name]

    def __contains__(self, name: str) -> bool:
        return name in self.datasets

    def __iter__(self) -> Iterator["Dataset"]:
        return (self[name] for name in self.datasets)

    @property
    def fingerprint(self) -> str:
        digest = hashlib.sha256()
        for ds in self:
            digest.update(ds.fingerprint.encode())
        return digest.hexdigest()[:16]

    def close(self) -> None:
        if self.is_zip:
            self._zstore.close()

    def __enter__(self) -> "Store":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"Store({str(self.path)!r}, datasets={self.datasets})"


class Dataset:
    """One dataset of a store: metadata, sequence table, templates, regions, stats, splits."""

    def __init__(self, store: Store, name: str) -> None:
        self.store = store
        self.name = name
        try:
            self.group = store.root[name]
            self.attrs: dict[str, Any] = dict(self.group.attrs.get(L.ATTRS_KEY, {}))
        except Exception as err:  # zarr raises many types on a corrupt zarr.json
            raise StoreError(f"{store.path}/{name}/zarr.json: corrupt or unreadable dataset metadata ({type(err).__name__}: {err})") from None
        _check_version(f"{store.path}/{name}", self.attrs, L.DATASET_FORMAT_NAME)
        try:
            self._frames = self.group[L.FRAMES]
            self._audio = self.group[L.AUDIO]
        except Exception as err:
            raise StoreError(f"{store.path}/{name}: frames or audio array missing or corrupt ({type(err).__name__}: {err}); run fdtools validate") from None
        self._frames_raw = ChunkFiles.for_array(self._frames)
        self._audio_raw = ChunkFiles.for_array(self._audio)
        self._index = {n: i for i, n in enumerate(self.sequences)}
        self._identity = self._folder_identity()

    # -- staleness ------------------------------------------------------------------------------
    def _folder_identity(self) -> tuple[int, int] | None:
        """(device, inode) of the dataset folder: an --overwrite moves a new folder in, with a new inode."""
        if self.store.is_zip or self.store.is_remote:
            return None  # a packed or published (read-only) store is never rewritten in place
        try:
            st = os.stat(self.store.path / self.name)
        except FileNotFoundError:
            return (-1, -1)
        return (st.st_dev, st.st_ino)

    def check_fresh(self) -> None:
        """StaleStoreError when the dataset was replaced (or removed) since this handle opened it."""
        if self._identity is not None and self._folder_identity() != self._identity:
            raise StaleStoreError(f"{self.store.path}/{self.name}: the dataset was replaced or removed after this handle opened it "
                                  "(an --overwrite ingest?); open the store again")

    # -- metadata -------------------------------------------------------------------------------
    kind = property(lambda self: self.attrs["kind"])
    fps = property(lambda self: float(self.attrs["fps"]))
    units = property(lambda self: self.attrs["units"])
    normalization = property(lambda self: self.attrs.get("normalization", {}))
    subjects = property(lambda self: list(self.attrs["subjects"]))
    n_channels = property(lambda self: int(self.attrs["n_channels"]))
    n_vertices = property(lambda self: self.attrs.get("n_vertices"))
    topology_id = property(lambda self: self.attrs.get("topology_id"))
    channel_groups = property(lambda self: dict(self.attrs.get("channel_groups", {})))

    @property
    def channel_names(self) -> list[str] | None:
        names = self.attrs.get("channel_names")
        return list(names) if names is not None else None

    @cached_property
    def _columns(self) -> dict[str, np.ndarray]:
        from fdtools.store.validate import declared_size_problem

        seqs = self.group[L.SEQUENCES]
        cols = {}
        for col in L.TABLE_COLUMNS:
            inflated = declared_size_problem(seqs[col])
            if inflated is not None:
                raise StoreError(f"{self.store.path}/{self.name}/{L.SEQUENCES}/{col}: {inflated}")
            values = seqs[col][:] if int(self.attrs["n_sequences"]) else np.zeros(0)
            if col in L.JSON_COLUMNS:
                values = np.array([json.loads(v) for v in values], dtype=object)
            cols[col] = values
        return cols

    @property
    def sequences(self) -> list[str]:
        return [str(n) for n in self._columns["name"]]

    @cached_property
    def table(self):
        """The sequence table as a pandas DataFrame (one row per sequence, store order)."""
        import pandas as pd

        cols = dict(self._columns)
        cols["sentence"] = [s if s != "" else None for s in cols["sentence"]]
        cols["audio_file"] = [s if s != "" else None for s in cols["audio_file"]]
        return pd.DataFrame({c: list(v) for c, v in cols.items()})

    def row(self, name: str) -> dict[str, Any]:
        if name not in self._index:
            raise StoreError(f"{self.store.path}/{self.name}: no sequence {name!r}")
        i = self._index[name]
        return {c: (v[i].item() if isinstance(v[i], np.generic) else v[i]) for c, v in self._columns.items()}

    @property
    def has_filled_frames(self) -> bool:
        """Whether ingest filled any frame (tracking loss, gaps): then ``Sequence.valid`` is worth reading."""
        return int(self.attrs.get("n_filled_frames", 0)) > 0

    @cached_property
    def _valid_raw(self) -> ChunkFiles | None:
        return ChunkFiles.for_array(self.group[L.VALID]) if L.VALID in self.group else None

    @cached_property
    def faces(self) -> np.ndarray | None:
        return self.group[L.FACES][:].astype(np.int64) if L.FACES in self.group else None

    @cached_property
    def templates(self) -> dict[str, np.ndarray]:
        if L.TEMPLATES not in self.group:
            return {}
        data = self.group[L.TEMPLATES][:]
        return {s: data[i] for i, s in enumerate(self.attrs.get("template_subjects", []))}

    @cached_property
    def regions(self) -> dict[str, np.ndarray]:
        if L.REGIONS not in self.group:
            return {}
        group = self.group[L.REGIONS]
        return {name: group[name][:] for name in sorted(self.attrs.get("regions", {}))}

    def region_channels(self, name: str) -> np.ndarray:
        """Column indices into ``frames`` of a vertex region or a rig channel group."""
        if self.kind == "vertex":
            if name not in self.regions:
                raise StoreError(f"{self.name}: no region {name!r} (regions: {', '.join(self.regions) or 'none'})")
            v = self.regions[name]
            return (3 * v[:, None] + np.arange(3)[None, :]).reshape(-1)
        groups = self.channel_groups
        if name not in groups:
            raise StoreError(f"{self.name}: no channel group {name!r} (groups: {', '.join(groups) or 'none'})")
        lookup = {c: i for i, c in enumerate(self.channel_names or [])}
        return np.array([lookup[c] for c in groups[name]], dtype=np.int64)

    def _read_stats(self, group_name: str) -> dict[str, Any]:
        if group_name not in self.group:
            return {}
        group = self.group[group_name]
        stats: dict[str, Any] = {name: group[name][:] for name in L.STAT_NAMES}
        stats["count"] = int(self.attrs["stats"]["count"])
        return stats

    @cached_property
    def stats(self) -> dict[str, Any]:
        """Exact per-channel mean, std, min, max (arrays of shape (C,)) and the frame count."""
        return self._read_stats(L.STATS)

    @cached_property
    def stats_displacement(self) -> dict[str, Any]:
        """The same statistics over frames minus the subject template (vertex datasets)."""
        return self._read_stats(L.STATS_DISPLACEMENT)

    def compute_stats(self, names: Iterable[str], *, displacement: bool = False) -> dict[str, Any]:
        """Exact per-channel stats over the given sequences only (e.g. a training split), streamed.

        ``displacement=True`` gives the statistics of frames minus the subject template.
        """
        from fdtools.store.stats import RunningStats

        stats = RunningStats(self.n_channels)
        for name in dict.fromkeys(names):  # each sequence once, in order
            seq = self.sequence(name)
            rows = max(1, (16 << 20) // (4 * self.n_channels))
            offset = seq.template.reshape(1, -1) if displacement and seq.template is not None else 0.0
            for start in range(0, seq.n_frames, rows):  # ~16 MiB at a time, whatever the take length
                stats.update(seq.read_frames(start, start + rows) - offset)
        if not stats.count:
            raise StoreError(f"{self.name}: no frames to compute statistics over")
        return {**stats.as_arrays(), "count": stats.count}

    @property
    def splits(self) -> dict[str, dict[str, list[str]]]:
        return {scheme: {k: list(v) for k, v in info["splits"].items()} for scheme, info in self.attrs.get("splits", {}).items()}

    def split_info(self, scheme: str) -> dict[str, Any]:
        info = self.attrs.get("splits", {}).get(scheme)
        if info is None:
            raise StoreError(f"{self.name}: no split scheme {scheme!r} (schemes: {', '.join(self.attrs.get('splits', {})) or 'none'})")
        return {k: v for k, v in info.items() if k != "splits"}

    @property
    def fingerprint(self) -> str:
        digest = hashlib.sha256(self.name.encode())
        cols = self._columns
        for name, count, sha in zip(cols["name"], cols["frame_count"], cols["source_sha256"]):
            digest.update(f"{name}:{count}:{sha};".encode())
        return digest.hexdigest()[:16]

    # -- sequences ------------------------------------------------------------------------------

    def sequence(self, name: str) -> "Sequence":
        return Sequence(self, self.row(name))

    def __iter__(self) -> Iterator["Sequence"]:
        return (self.sequence(n) for n in self.sequences)

    def __len__(self) -> int:
        return len(self._index)

    # -- writing splits and features (mode "r+") ------------------------------------------------

    def _require_writable(self) -> Path:
        if self.store.mode != "r+" or self.store.is_zip:
            raise StoreError(f"{self.store.path}: opened read-only; use open_store(path, mode='r+') to write")
        return self.store.path / self.name

    def _update_attrs(self, update) -> None:
        group_dir = self._require_writable()
        with metadata_lock(self.store.path):  # another process may be adding splits or features
            self.attrs = update_zarr_attrs(group_dir, L.ATTRS_KEY, update)
            refresh_consolidated(self.store.path)  # a published store's consolidated metadata stays current

    def write_split(self, scheme: str, splits: dict[str, list[str]], *, params: dict[str, Any] | None = None, seed: int | None = None) -> dict[str, Any]:
        """Record split ``scheme`` (split name -> sequence names); replaces an existing one."""
        self._require_writable()
        unknown = sorted({n.split("@")[0] for names in splits.values() for n in names} - set(self._index))
        if unknown:
            raise StoreError(f"{self.name}: split {scheme!r} names unknown sequences: {', '.join(unknown[:10])}")
        canonical = json.dumps({k: list(v) for k, v in sorted(splits.items())}, sort_keys=True)
        info = {
            "splits": {k: list(v) for k, v in splits.items()},
            "counts": {k: len(v) for k, v in splits.items()},
            "params": to_jsonable(params or {}),
            "seed": seed,
            "hash": hashlib.sha256(canonical.encode()).hexdigest()[:16],
            "created": now_iso(),
        }
        self._update_attrs(lambda a: {**a, "splits": {**a.get("splits", {}), scheme: info}})
        return info

    @property
    def feature_keys(self) -> list[str]:
        return sorted(self.attrs.get("features", {}))

    def features(self, key: str) -> "FeatureSet":
        if key not in self.attrs.get("features", {}):
            raise StoreError(f"{self.name}: no cached features {key!r} (cached: {', '.join(self.feature_keys) or 'none'}); run `fdtools features`")
        return FeatureSet(self, key)

    def write_features(self, key: str, items: Iterable[tuple[str, np.ndarray]], *, attrs: dict[str, Any] | None = None) -> None:
        """Stream per-sequence arrays (N_i, D) into features/<key>; atomic, replaces an existing key."""
        ds_dir = self._require_writable()
        if not key or "/" in key or key.startswith("."):
            raise StoreError(f"invalid feature key {key!r}")
        features_dir = ds_dir / L.FEATURES
        if not (features_dir / "zarr.json").exists():
            zarr.open_group(str(features_dir), mode="a", zarr_format=3)
        staging = features_dir / f".{key}.{uuid.uuid4().hex[:8]}.partial"
        group = zarr.open_group(str(staging), mode="w", zarr_format=3)
        data = None
        names, offsets, total = [], [0], 0
        for name, array in items:
            array = np.ascontiguousarray(array, dtype=np.float32)
            if array.ndim != 2:
                raise StoreError(f"features {key!r} for {name}: expected a 2-D array, got shape {array.shape}")
            if data is None:
                rows = max(1, min(8192, (1 << 20) // (4 * array.shape[1])))
                data = group.create_array("data", shape=(0, array.shape[1]), chunks=(rows, array.shape[1]), dtype="float32", compressors=L.default_compressors())
            data.resize((total + len(array), array.shape[1]))
            data[total:total + len(array)] = array
            total += len(array)
            names.append(name)
            offsets.append(total)
        if data is None:
            shutil.rmtree(staging)
            raise StoreError(f"features {key!r}: no sequence given")
        off = group.create_array("offsets", shape=(len(offsets),), chunks=(len(offsets),), dtype="int64")
        off[:] = np.array(offsets, np.int64)
        nm = group.create_array("names", shape=(len(names),), chunks=(len(names),), dtype=str)
        nm[:] = np.array(names, dtype=object)
        meta = {**to_jsonable(attrs or {}), "dim": int(data.shape[1]), "n_sequences": len(names), "created": now_iso()}
        group.attrs[L.ATTRS_KEY] = meta
        target = features_dir / key
        trash = features_dir / f".{key}.{uuid.uuid4().hex[:8]}.old"
        if target.exists():
            os.replace(target, trash)
        os.replace(staging, target)
        self._update_attrs(lambda a: {**a, "features": {**a.get("features", {}), key: meta}})
        shutil.rmtree(trash, ignore_errors=True)

    def __repr__(self) -> str:
        return f"Dataset({self.name!r}, kind={self.kind!r}, sequences={len(self)}, fps={self.fps})"


class FeatureSet:
    """Cached per-sequence features (e.g. frozen HuBERT outputs) of one dataset."""

    def __init__(self, dataset: Dataset, key: str) -> None:
        group = dataset.group[L.FEATURES][key]
        self.key = key
        self.attrs: dict[str, Any] = dict(group.attrs.get(L.ATTRS_KEY, {}))
        self._data = group["data"]
        self._data_raw = ChunkFiles.for_array(self._data)
        self._offsets = group["offsets"][:]
        self._index = {str(n): i for i, n in enumerate(group["names"][:])}

    def has(self, name: str) -> bool:
        return name in self._index

    @property
    def names(self) -> list[str]:
        return list(self._index)

    def get(self, name: str) -> np.ndarray:
        if name not in self._index:
            raise StoreError(f"features {self.key!r}: no entry for sequence {name!r}")
        i = self._index[name]
        start, stop = int(self._offsets[i]), int(self._offsets[i + 1])
        return self._data_raw.read(start, stop) if self._data_raw is not None else self._data[start:stop]


class Sequence:
    """One sequence: frames (T, C), audio (S,) at 16 kHz, and its metadata. Reads lazily."""

    def __init__(self, dataset: Dataset, row: dict[str, Any]) -> None:
        self.dataset = dataset
        self.row = row
        self.name: str = row["name"]
        self.subject: str = row["subject"]
        self.sentence: str | None = row["sentence"] or None
        self.labels: dict[str, Any] = row["labels"]
        self.notes: dict[str, Any] = row["notes"]
        self.fps = float(row["fps"])
        self.n_frames = int(row["frame_count"])
        self.n_samples = int(row["audio_count"])
        self._f0 = int(row["frame_offset"])
        self._a0 = int(row["audio_offset"])

    @property
    def duration(self) -> float:
        return self.n_frames / self.fps

    @property
    def frames(self) -> np.ndarray:
        return self.read_frames(0, self.n_frames)

    def read_frames(self, start: int, stop: int) -> np.ndarray:
        """Frames [start, stop) of this sequence, reading only the chunks that hold them."""
        start, stop = max(0, int(start)), min(self.n_frames, int(stop))
        if stop <= start:
            return np.zeros((0, self.dataset.n_channels), np.float32)
        self.dataset.check_fresh()
        if self.dataset._frames_raw is not None:
            return self.dataset._frames_raw.read(self._f0 + start, self._f0 + stop)
        with zarr.config.set({"async.concurrency": READ_CONCURRENCY}):
            return self.dataset._frames[self._f0 + start:self._f0 + stop]

    @property
    def vertices(self) -> np.ndarray:
        if self.dataset.kind != "vertex":
            raise StoreError(f"{self.dataset.name}: a rig dataset has no vertices")
        return self.frames.reshape(self.n_frames, -1, 3)

    @property
    def audio(self) -> np.ndarray:
        return self.read_audio(0, self.n_samples)

    def read_audio(self, start: int, stop: int) -> np.ndarray:
        start, stop = max(0, int(start)), min(self.n_samples, int(stop))
        if stop <= start:
            return np.zeros(0, np.float32)
        self.dataset.check_fresh()
        if self.dataset._audio_raw is not None:
            return self.dataset._audio_raw.read(self._a0 + start, self._a0 + stop)
        return self.dataset._audio[self._a0 + start:self._a0 + stop]

    def window(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """Frames and audio between t0 and t1 seconds (frame i sits at time i / fps)."""
        f0, f1 = int(round(t0 * self.fps)), int(round(t1 * self.fps))
        rate = L.AUDIO_SAMPLE_RATE
        return self.read_frames(f0, f1), self.read_audio(int(round(f0 * rate / self.fps)), int(round(f1 * rate / self.fps)))

    @property
    def timestamps(self) -> np.ndarray | None:
        self.dataset.check_fresh()
        stamps = self.dataset.group[L.TIMESTAMPS][self._f0:self._f0 + self.n_frames]
        return None if np.isnan(stamps).all() else stamps

    @property
    def valid(self) -> np.ndarray:
        """(T,) uint8: 1 where the frame holds source data, 0 where ingest filled it (tracking loss, gaps)."""
        return self.read_valid(0, self.n_frames)

    def read_valid(self, start: int, stop: int) -> np.ndarray:
        """Validity mask of frames [start, stop) (all 1 in a dataset without filled frames)."""
        start, stop = max(0, int(start)), min(self.n_frames, int(stop))
        self.dataset.check_fresh()
        if stop <= start or not self.dataset.has_filled_frames:
            return np.ones(max(0, stop - start), np.uint8)
        raw = self.dataset._valid_raw
        return raw.read(self._f0 + start, self._f0 + stop) if raw is not None else self.dataset.group[L.VALID][self._f0 + start:self._f0 + stop]

    @property
    def template(self) -> np.ndarray | None:
        return self.dataset.templates.get(self.subject)

    def __repr__(self) -> str:
        return f"Sequence({self.name!r}, subject={self.subject!r}, frames={self.n_frames}, fps={self.fps})"
