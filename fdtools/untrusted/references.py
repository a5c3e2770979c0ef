"""Files that a file names: resolved only inside its own folder.

A glTF ``buffers[].uri``, a USD sublayer or reference, a chunk the viewer serves: each is a path
written by whoever made the file, so a hostile one could name ``/etc/passwd``, ``../../secret`` or a
symlink that leads out. :func:`resolve_inside` is the one rule every reader and the viewer apply: the
reference must be relative, must not climb out with ``..``, and must still lie inside the folder once
symlinks are resolved. ``data:`` URIs are decoded only up to :data:`MAX_DATA_URI_BYTES`.
"""

from __future__ import annotations

import base64
import binascii
from pathlib import Path, PurePosixPath
from urllib.parse import unquote

from fdtools.errors import FormatError

MAX_DATA_URI_BYTES = 512 * 2**20


def is_inside(path: Path, folder: Path) -> bool:
    """Whether ``path`` lies inside ``folder`` once both are resolved (symlinks followed)."""
    try:
        path.resolve().relative_to(folder.resolve())
    except (ValueError, OSError, RuntimeError):  # RuntimeError: a symlink loop
        return False
    return True


def resolve_inside(folder: Path, reference: str, source: object, what: str) -> Path:
    """The file ``reference`` (relative, URL-quoted as glTF writes it) names inside ``folder``.

    FormatError naming ``source`` (the file that holds the reference) and ``what`` (e.g. "buffer 0")
    when it is absolute, has a scheme, climbs out with ``..`` or leads out through a symlink."""
    text = unquote(reference)
    posix = PurePosixPath(text.replace("\\", "/"))
    if ":" in text.split("/")[0] or posix.is_absolute() or text.startswith(("/", "\\")):
        raise FormatError(source, f"{what}: {reference!r} is not a path relative to the file's folder")
    if ".." in posix.parts:
        raise FormatError(source, f"{what}: {reference!r} climbs out of the file's folder ('..')")
    target = Path(folder, *posix.parts)
    if not is_inside(target, folder):
        raise FormatError(source, f"{what}: {reference!r} leads out of the file's folder (a symlink)")
    return target


def decode_data_uri(uri: str, source: object, what: str) -> bytes:
    """The bytes of a base64 ``data:`` URI, refused before decoding when over :data:`MAX_DATA_URI_BYTES`."""
    header, sep, payload = uri.partition(",")
    if not sep or ";base64" not in header:
        raise FormatError(source, f"{what}: a data: URI that is not base64")
    if len(payload) * 3 // 4 > MAX_DATA_URI_BYTES:
        raise FormatError(source, f"{what}: a data: URI of about {len(payload) * 3 // 4} bytes (at most {MAX_DATA_URI_BYTES})")
    try:
        return base64.b64decode(payload, validate=True)
    except (binascii.Error, ValueError) as err:
        raise FormatError(source, f"{what}: a data: URI that is not valid base64 ({err})") from None


def links_leading_out(folder: Path, limit: int = 5) -> list[Path]:
    """Symlinks under ``folder`` (files or folders, not followed) whose target lies outside it; at most ``limit``."""
    import os

    folder = Path(folder)
    root = folder.resolve()
    found: list[Path] = []
    for current, dirs, files in os.walk(folder, followlinks=False):
        for name in dirs + files:
            path = Path(current, name)
            if path.is_symlink() and not is_inside(path, root):
                found.append(path)
                if len(found) >= limit:
                    return found
    return found
