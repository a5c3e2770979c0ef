"""A fast path for hot reads and appends: row ranges of an uncompressed local array, as chunk files.

zarr-python spends ~1 ms of fixed overhead per call (event loop hand-off, codec pipeline), which
dominates when a training window of a rig dataset is a few kilobytes, or when a writer appends many
short takes. For arrays the store keeps uncompressed (the default) in a directory store, a chunk file
is exactly the chunk's raw little-endian bytes (zarr v3 ``bytes`` codec, edge chunks stored
full-size), so a window is one ``np.fromfile`` per touched chunk and an append one ``tofile``. zarr
still owns the array metadata (shape, resize); any other layout (compression, sharding, zip) keeps
using zarr for the data too.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import zarr
from zarr.codecs import BytesCodec


_FADVISE = hasattr(os, "posix_fadvise")  # not on macOS or Windows


class ChunkFiles:
    """Raw chunk files of a plain chunked array: read or write ``[start, stop)`` along axis 0 of a plain chunked array; see :meth:`for_array`."""

    def __init__(self, directory: Path, chunk_rows: int, row_shape: tuple[int, ...], dtype: np.dtype, fill_value: object) -> None:
        self.directory = directory
        self.chunk_rows = chunk_rows
        self.row_shape = row_shape
        self.row_items = int(np.prod(row_shape, dtype=np.int64))
        self.dtype = dtype
        self.fill_value = fill_value

    @classmethod
    def for_array(cls, array: zarr.Array) -> "ChunkFiles | None":
        """A reader when ``array`` is uncompressed, unsharded, chunked only along axis 0, in a LocalStore."""
        store = array.store
        if not isinstance(store, zarr.storage.LocalStore) or array.shards is not None:
            return None
        meta = array.metadata
        codecs = getattr(meta, "codecs", ())
        if len(codecs) != 1 or not isinstance(codecs[0], BytesCodec):
            return None
        endian = getattr(codecs[0], "endian", None)
        if array.dtype.itemsize > 1 and (endian is None or str(getattr(endian, "value", endian)) != "little"):
            return None
        if getattr(meta.chunk_key_encoding, "separator", None) != "/" or type(meta.chunk_key_encoding).__name__ != "DefaultChunkKeyEncoding":
            return None
        if tuple(array.chunks[1:]) != tuple(array.shape[1:]):
            return None
        directory = Path(store.root) / array.path
        return cls(directory, int(array.chunks[0]), tuple(array.shape[1:]), np.dtype(array.dtype).newbyteorder("<"), array.fill_value)

    def _chunk_path(self, index: int) -> Path:
        return self.directory.joinpath("c", str(index), *(["0"] * len(self.row_shape)))

    def chunk_size(self, index: int) -> int | None:
        """Bytes of chunk file ``index`` (None when it does not exist)."""
        try:
            return self._chunk_path(index).stat().st_size
        except FileNotFoundError:
            return None

    def read(self, start: int, stop: int) -> np.ndarray:
        """Rows ``[start, stop)``, read straight into the returned array (one copy out of the page cache)."""
        out = np.empty((stop - start,) + self.row_shape, dtype=self.dtype.newbyteorder("="))
        flat = out.reshape(stop - start, self.row_items) if self.row_shape else out.reshape(-1, 1)
        into = memoryview(out.reshape(-1)).cast("B")
        row_bytes = self.row_items * self.dtype.itemsize
        row = start
        while row < stop:
            index, within = divmod(row, self.chunk_rows)
            take = min(stop - row, self.chunk_rows - within)
            path = self._chunk_path(index)
            try:
                chunk_file = open(path, "rb", buffering=0)
            except FileNotFoundError:  # a chunk never written holds the fill value
                flat[row - start:row - start + take] = self.fill_value
                row += take
                continue
            with chunk_file:
                offset, size = within * row_bytes, take * row_bytes
                if _FADVISE:  # ask for the whole range at once: the kernel reads it in large blocks, not page by page
                    os.posix_fadvise(chunk_file.fileno(), offset, size, os.POSIX_FADV_WILLNEED)
                chunk_file.seek(offset)
                got = chunk_file.readinto(into[(row - start) * row_bytes:(row - start) * row_bytes + size])
            if got != size:
                raise OSError(f"{path}: chunk file is shorter than its chunk")
            row += take
        return out

    def write(self, start: int, rows: np.ndarray) -> None:
        """Write ``rows`` at row ``start``; chunks only partly covered keep their other rows."""
        rows = np.ascontiguousarray(rows, dtype=self.dtype).reshape(len(rows), -1) if self.row_shape else np.ascontiguousarray(rows, dtype=self.dtype).reshape(-1, 1)
        done = 0
        while done < len(rows):
            index, within = divmod(start + done, self.chunk_rows)
            take = min(len(rows) - done, self.chunk_rows - within)
            path = self._chunk_path(index)
            path.parent.mkdir(parents=True, exist_ok=True)
            if within == 0 and take == self.chunk_rows:
                rows[done:done + take].tofile(path)
            else:  # read-modify-write of a partly covered chunk, stored full-size as zarr expects
                full = self.chunk_rows * self.row_items
                try:
                    chunk = np.fromfile(path, dtype=self.dtype, count=full)
                except FileNotFoundError:
                    chunk = np.array([], dtype=self.dtype)
                if chunk.size != full:
                    chunk = np.full(full, self.fill_value, dtype=self.dtype)
                chunk.reshape(self.chunk_rows, -1)[within:within + take] = rows[done:done + take]
                chunk.tofile(path)
            done += take

