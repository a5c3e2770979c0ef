"""Archives (zipped stores, per-sequence tars) opened with their claims bounded.

A few bytes of archive can claim gigabytes: a deflated zip member of 2 GB of zeros, a tar whose
GNU long-name or PAX header says it is 1 GiB long (tarfile reads such a header whole into memory).
:func:`zip_problems` checks a zip's directory before any member is read (names that climb out,
sizes and compression ratios beyond bounds, members that do not fit in the file), and
:func:`open_tar` opens a tar whose extended headers are refused above :data:`MAX_TAR_HEADER_BYTES`.
"""

from __future__ import annotations

import tarfile
import zipfile
from pathlib import Path, PurePosixPath

MAX_ZIP_MEMBER_BYTES = 4 * 2**30
MAX_ZIP_RATIO = 100  # chunks of a packed store are stored; no real member compresses 100:1
MAX_ZIP_MEMBERS = 2_000_000
MAX_TAR_HEADER_BYTES = 1 << 20  # a long name or a PAX record set; real ones are a few hundred bytes

_EXTENDED_HEADERS = {tarfile.GNUTYPE_LONGNAME: "GNU long-name", tarfile.GNUTYPE_LONGLINK: "GNU long-link",
                     tarfile.XHDTYPE: "PAX", tarfile.XGLTYPE: "PAX global", tarfile.SOLARIS_XHDTYPE: "Solaris extended"}


def zip_problems(path: str | Path, limit: int = 20) -> list[str]:
    """Every problem (at most ``limit``) of a zip's directory that makes it unsafe to read; [] when safe."""
    path = Path(path)
    size = path.stat().st_size
    problems: list[str] = []
    try:
        with zipfile.ZipFile(path) as archive:
            members = archive.infolist()
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as err:  # ValueError: a negative offset or size
        return [f"{path}: not a readable zip ({err})"]
    if len(members) > MAX_ZIP_MEMBERS:
        return [f"{path}: {len(members)} members (at most {MAX_ZIP_MEMBERS})"]
    for member in members:
        name = member.filename
        parts = PurePosixPath(name.replace("\\", "/")).parts
        if name.startswith(("/", "\\")) or (parts and ":" in parts[0]) or ".." in parts:
            problems.append(f"{path}: member {name!r} names a path outside the archive")
        elif member.file_size > MAX_ZIP_MEMBER_BYTES:
            problems.append(f"{path}: member {name!r} claims {member.file_size} bytes (at most {MAX_ZIP_MEMBER_BYTES})")
        elif member.compress_type != zipfile.ZIP_STORED and member.file_size > 1 << 20 and member.file_size > MAX_ZIP_RATIO * max(member.compress_size, 1):
            problems.append(f"{path}: member {name!r} inflates {member.compress_size} bytes to {member.file_size} "
                            f"(more than {MAX_ZIP_RATIO}:1; a zip bomb?)")
        elif member.compress_type == zipfile.ZIP_STORED and member.compress_size != member.file_size:
            problems.append(f"{path}: stored member {name!r} claims {member.file_size} bytes but holds {member.compress_size}")
        elif member.header_offset + member.compress_size > size:
            problems.append(f"{path}: member {name!r} ends past the end of the file (truncated?)")
        if len(problems) >= limit:
            break
    return problems


class TarHeaderError(tarfile.TarError):
    """A tar extended header (long name, PAX records) larger than :data:`MAX_TAR_HEADER_BYTES`."""


class _BoundedTarInfo(tarfile.TarInfo):
    def _proc_member(self, tarfile_obj):  # noqa: ANN001, ANN202 - tarfile's hook, called before the header's data is read
        kind = _EXTENDED_HEADERS.get(self.type)
        if kind is not None and self.size > MAX_TAR_HEADER_BYTES:
            raise TarHeaderError(f"a {kind} header of {self.size} bytes (at most {MAX_TAR_HEADER_BYTES})")
        return super()._proc_member(tarfile_obj)


def open_tar(path: str | Path) -> tarfile.TarFile:
    """``tarfile.open(path, "r:*")`` whose long-name and PAX headers are bounded (TarHeaderError beyond)."""
    return tarfile.open(path, "r:*", tarinfo=_BoundedTarInfo)
