"""Advisory inter-process locks beside a store (``fcntl.flock``; a no-op where fcntl is missing).

* ``metadata_lock(store)`` serialises read-modify-write updates of ``zarr.json`` attributes, so two
  processes adding datasets, splits or features at once cannot lose each other's entry.
* ``writer_lock(partial)`` is held by a dataset writer for its whole life, so a second ingest of the
  same dataset fails at once instead of writing into the same partial folder.

Locks die with their process, so a crash never leaves a store locked.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import IO, Iterator

from fdtools.errors import StoreError

try:
    import fcntl
except ImportError:  # Windows: no advisory locks; single-writer use is still safe
    fcntl = None  # type: ignore[assignment]


def _lock_file(path: Path) -> IO[str]:
    path.parent.mkdir(parents=True, exist_ok=True)
    return open(path, "a")


@contextlib.contextmanager
def metadata_lock(store: Path) -> Iterator[None]:
    """Exclusive lock for updating the metadata of ``store`` (blocks until it is free)."""
    handle = _lock_file(store.parent / f".{store.name}.lock")
    try:
        if fcntl is not None:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX)
        yield
    finally:
        handle.close()  # closing releases the lock


class WriterLock:
    """Held while a dataset is being written into its partial folder."""

    def __init__(self, partial: Path) -> None:
        self.path = partial.parent / f"{partial.name}.lock"
        self.handle: IO[str] | None = _lock_file(self.path)
        if fcntl is not None:
            try:
                fcntl.flock(self.handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                self.handle.close()
                self.handle = None
                raise StoreError(f"{partial}: another fdtools process is writing this dataset right now") from None

    def release(self) -> None:
        if self.handle is not None:
            with contextlib.suppress(OSError):
                os.unlink(self.path)
            self.handle.close()
            self.handle = None
