"""``fdtools pack``: a zipped, read-only copy of a store (zarr v3 ZipStore layout, stored uncompressed)."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

from fdtools.errors import StoreError
from fdtools.outputs import check_output_file
from fdtools.store.reader import open_store


def is_debris(name: str) -> bool:
    """Leftovers of interrupted or concurrent writes (``*.partial`` staging, ``*.lock`` files): never packed."""
    return name.endswith(".partial") or name.endswith(".lock")


def pack_store(path: str | Path, out: str | Path) -> Path:
    """Write ``out`` (a .zip) holding every file of the store but write debris; atomic (temp file + rename)."""
    path, out = Path(path), Path(out)
    open_store(path).close()  # refuse to pack something that is not a store
    if out.suffix != ".zip":
        raise StoreError(f"{out}: a packed store must end in .zip")
    check_output_file(out, outside=path)
    tmp = out.with_name(f".{out.name}.partial")
    # Chunks are stored uncompressed (layout.default_compressors); ZIP_STORED keeps each one a contiguous, directly readable range.
    try:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
            for dirpath, dirs, files in os.walk(path):  # top-down, folders sorted in place: a stable member order
                dirs[:] = sorted(d for d in dirs if not is_debris(d))
                for fname in sorted(f for f in files if not is_debris(f)):
                    full = Path(dirpath) / fname
                    zf.write(full, full.relative_to(path).as_posix())
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return out
