"""Advisory inter-process locks beside a store, on every platform (``filelock``: ``fcntl.flock`` on
POSIX, ``msvcrt.locking`` on Windows).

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
from typing import Iterator

from filelock import FileLock, Timeout

from fdtools.errors import StoreError


def _file_lock(path: Path) -> FileLock:
    path.parent.mkdir(parents=True, exist_ok=True)
    # not thread-local and not a per-path singleton: each holder is its own lock, as with flock
    return FileLock(str(path), thread_local=False, is_singleton=False)


@contextlib.contextmanager
def metadata_lock(store: Path) -> Iterator[None]:
    """Exclusive lock for updating the metadata of ``store`` (blocks until it is free)."""
    with _file_lock(store.parent / f".{store.name}.lock"):
        yield


class WriterLock:
    """Held while a dataset is being written into its partial folder."""

    def __init__(self, partial: Path) -> None:
        self.path = partial.parent / f"{partial.name}.lock"
        self.lock: FileLock | None = _file_lock(self.path)
        try:
            self.lock.acquire(timeout=0)
        except Timeout:
            self.lock = None
            raise StoreError(f"{partial}: another fdtools process is writing this dataset right now") from None

    def release(self) -> None:
        if self.lock is not None:
            with contextlib.suppress(OSError):
                os.unlink(self.path)
            self.lock.release()
            self.lock = None


def writer_lock_held(partial: Path) -> bool:
    """Whether a live process holds the WriterLock of ``partial`` (a write in progress, not debris)."""
    path = partial.parent / f"{partial.name}.lock"
    if not path.exists():  # a writer creates its lock file before writing and removes it when done
        return False
    probe = _file_lock(path)
    try:
        probe.acquire(timeout=0)
    except Timeout:
        return True
    except OSError:
        return False
    probe.release()
    return False
