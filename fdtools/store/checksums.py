"""Per-chunk checksums of the bulk arrays (frames, audio, timestamps, valid).

Each chunk's CRC-32C is taken over its *logical* rows (an edge chunk only over the rows the array
holds) as little-endian bytes, so it does not depend on the codec or on how the chunk is stored
(raw chunk files, zarr's codec pipeline, a zip). The writer streams rows through
:class:`ChunkDigests` as it appends them; ``validate`` recomputes them from what it reads back.
A chunk file that is deleted reads back as the fill value and fails its checksum unless the chunk
really held only the fill value (zarr skips writing such chunks), which is then no loss.
"""

from __future__ import annotations

import google_crc32c  # zarr's own dependency for its crc32c codec; hardware-accelerated where the CPU allows
import numpy as np


def rows_crc(rows: np.ndarray, crc: int = 0) -> int:
    """CRC-32C of ``rows`` as contiguous little-endian bytes, continuing from ``crc``."""
    data = np.ascontiguousarray(rows, dtype=np.asarray(rows).dtype.newbyteorder("<"))
    return int(google_crc32c.extend(crc, memoryview(data).cast("B")))


class ChunkDigests:
    """Streaming per-chunk CRC-32C of rows appended in order along axis 0."""

    def __init__(self, chunk_rows: int, digests: list[int] | None = None, partial_rows: np.ndarray | None = None) -> None:
        self.chunk_rows = chunk_rows
        self.digests: list[int] = list(digests or [])  # of the completed chunks
        self._crc = 0
        self._rows = 0  # rows of the chunk in progress
        if partial_rows is not None and len(partial_rows):
            self.update(partial_rows)

    def update(self, rows: np.ndarray) -> None:
        done = 0
        while done < len(rows):
            take = min(len(rows) - done, self.chunk_rows - self._rows)
            self._crc = rows_crc(rows[done:done + take], self._crc)
            self._rows += take
            done += take
            if self._rows == self.chunk_rows:
                self.digests.append(self._crc)
                self._crc, self._rows = 0, 0

    def extend_chunks(self, digests: list[int]) -> None:
        """Record whole chunks whose digests were taken elsewhere (by the worker that wrote them)."""
        if self._rows:
            raise ValueError("whole chunks can only follow a chunk boundary")
        self.digests.extend(digests)

    def final(self) -> list[int]:
        """Digests of every chunk, the partial last one included."""
        return self.digests + ([self._crc] if self._rows else [])


def fill_crc(n_rows: int, row_shape: tuple[int, ...], dtype: np.dtype, fill_value: object) -> int:
    """CRC-32C of ``n_rows`` rows holding only the fill value (what a never-written chunk reads as)."""
    return rows_crc(np.full((n_rows,) + tuple(row_shape), fill_value, dtype=dtype))
