"""Where a command may write: never into a store it did not mean to write, never over a file that is
not the kind of output asked for, and only where it can write at all; each refusal is one line."""

from __future__ import annotations

import os
from pathlib import Path

from fdtools.errors import ConfigError


def enclosing_store(path: str | Path) -> Path | None:
    """The zarr store (or group of one) that ``path`` is, or lies inside, if any."""
    current = Path(os.path.abspath(path))
    for folder in (current, *current.parents):
        if (folder / "zarr.json").is_file():
            top = folder
            for parent in folder.parents:  # the outermost folder with zarr.json is the store itself
                if not (parent / "zarr.json").is_file():
                    break
                top = parent
            return top
    return None


def _nearest_existing(path: Path) -> Path:
    current = Path(os.path.abspath(path))
    while not current.exists() and current != current.parent:
        current = current.parent
    return current


def _check_writable(out: Path, option: str) -> None:
    folder = _nearest_existing(out if not out.exists() else (out if out.is_dir() else out.parent))
    if not folder.is_dir():
        raise ConfigError(f"{option} {out}: {folder} is a file, so nothing can be written below it")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {out}: cannot write in {folder} (permission denied)")


def check_output_folder(out: str | Path, option: str = "--out") -> None:
    """``out`` may become (or already is) an output folder outside every store."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{option} {out}: an existing file, not a folder")
    store = enclosing_store(out)
    if store is not None:
        raise ConfigError(f"{option} {out}: inside the store {store}; write exports outside a store")
    _check_writable(out, option)


def check_output_file(out: str | Path, option: str = "--out", *, outside: str | Path | None = None) -> None:
    """``out`` may become a file: not a folder, writable, and not inside the store ``outside``."""
    out = Path(out)
    if out.is_dir():
        raise ConfigError(f"{option} {out}: an existing folder, not a file")
    if outside is not None:
        root = Path(os.path.realpath(outside))
        target = Path(os.path.realpath(out))
        if target == root or root in target.parents:
            raise ConfigError(f"{option} {out}: inside {outside}, the store being read; write it elsewhere")
    _check_writable(out, option)
