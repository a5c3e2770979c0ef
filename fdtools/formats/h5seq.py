"""HDF5 mesh-sequence caches: one ``<sequence>.h5`` per sequence (h5py).

Layout: dataset ``vertices`` float32 ``(T, V, 3)`` (chunked per frame), attributes ``fps`` and,
optionally, ``units``; an optional dataset ``faces`` int ``(F, 3)``. ``fdtools ingest meshseq``
reads these beside (or instead of) folders of per-frame OBJ/PLY files, with ``<sequence>.wav``
next to each file; :func:`write_h5_sequence` writes one (atomically).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from fdtools.errors import ConfigError, FormatError

H5_SUFFIXES = (".h5", ".hdf5")


def _h5py():
    try:
        import h5py
    except ImportError:
        raise ConfigError("HDF5 mesh sequences need h5py: pip install 'fdtools[h5]'") from None
    return h5py


def write_h5_sequence(path: str | Path, vertices: np.ndarray, fps: float, *, faces: np.ndarray | None = None, units: str | None = None) -> None:
    """Write ``vertices`` ``(T, V, 3)`` (or ``(T, 3V)``) at ``fps`` to ``path``; never a half-written file."""
    h5py = _h5py()
    path = Path(path)
    frames = np.asarray(vertices, np.float32)
    frames = frames.reshape(len(frames), -1, 3)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        with h5py.File(tmp, "w") as handle:
            handle.create_dataset("vertices", data=frames, chunks=(1, *frames.shape[1:]) if len(frames) else None)
            handle.attrs["fps"] = float(fps)
            if units:
                handle.attrs["units"] = str(units)
            if faces is not None:
                handle.create_dataset("faces", data=np.asarray(faces, np.int64))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def read_h5_sequence(path: str | Path) -> tuple[np.ndarray, dict[str, Any]]:
    """``(vertices (T, V, 3) float32, attrs)`` of one HDF5 mesh sequence; FormatError naming the file."""
    h5py = _h5py()
    path = Path(path)
    try:
        with h5py.File(path, "r") as handle:
            if "vertices" not in handle:
                raise FormatError(path, "no 'vertices' dataset (expected float (T, V, 3))")
            data = handle["vertices"]
            if data.ndim != 3 or data.shape[2] != 3:
                raise FormatError(path, f"'vertices' must have shape (T, V, 3), got {data.shape}")
            vertices = np.asarray(data[...], np.float32)
            attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in handle.attrs.items()}
    except OSError as err:
        raise FormatError(path, f"not a readable HDF5 file ({err})") from err
    return vertices, attrs


__all__ = ["H5_SUFFIXES", "read_h5_sequence", "write_h5_sequence"]
