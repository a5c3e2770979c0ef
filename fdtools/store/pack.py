"""``fdtools pack``: a zipped, read-only copy of a store (zarr v3 ZipStore layout, stored uncompressed)."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

from fdtools.errors import StoreError
from fdtools.store.reader import open_store


def pack_store(path: str | Path, out: str | Path) -> Path:
    """Write ``out`` (a .zip) holding every file of the store; atomic (temp file + rename)."""
    path, out = Path(path), Path(out)
    open_store(path).close()  # refuse to pack something that is not a store
    if out.suffix != ".zip":
        raise StoreError(f"{out}: a packed store must end in .zip")
    tmp = out.with_name(f".{out.name}.partial")
    # Chunks are stored uncompressed (layout.default_compressors); ZIP_STORED keeps each one a contiguous, directly readable range.
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
        for dirpath, _, files in sorted(os.walk(path)):
            for fname in sorted(files):
                full = Path(dirpath) / fname
                zf.write(full, full.relative_to(path).as_posix())
    os.replace(tmp, out)
    return out
