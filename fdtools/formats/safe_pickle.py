"""Restricted unpickling for the dataset pickles (VOCASET, BIWI ``templates.pkl``, ...).

Pickles downloaded with a dataset are untrusted input: a plain :func:`pickle.load` can import and
call anything (``os.system``). :func:`safe_load` admits only what dict-of-numpy dataset pickles
need: numpy arrays, dtypes and scalars, plus builtin containers and scalars. Any other global the
pickle asks for raises :class:`fdtools.errors.UnsafePickleError` naming the file and the global,
before anything is called.

Python-2-era pickles (protocol 2, ``str`` payloads) are read with ``encoding="latin1"``, which is
what numpy needs to rebuild arrays whose raw bytes were pickled as Python 2 ``str``.
"""

from __future__ import annotations

import _compat_pickle
import io
import pickle
from pathlib import Path
from typing import IO, Any

from fdtools.errors import FormatError, SourceNotFoundError, UnsafePickleError

# (module, name) pairs a dataset pickle may reference. Both numpy 1 (numpy.core) and numpy 2
# (numpy._core) spellings are listed; Python 2 module names (__builtin__, ...) are mapped to their
# Python 3 names before the check.
_NUMPY_GLOBALS = {
    ("numpy", "ndarray"),
    ("numpy", "dtype"),
    ("numpy.core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"),
    ("numpy._core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "scalar"),
    ("numpy.core.numeric", "_frombuffer"),
    ("numpy._core.numeric", "_frombuffer"),
}
_BUILTIN_GLOBALS = {
    ("builtins", name)
    for name in ("dict", "list", "tuple", "set", "frozenset", "int", "float", "complex", "bool", "str", "bytes", "bytearray", "slice")
}
# Python 3 writes ``bytes`` at protocol <= 2 as _codecs.encode(text, "latin1"); it only encodes text.
_OTHER_GLOBALS = {("_codecs", "encode"), ("collections", "OrderedDict")}

ALLOWED_GLOBALS = frozenset(_NUMPY_GLOBALS | _BUILTIN_GLOBALS | _OTHER_GLOBALS)


class _RestrictedUnpickler(pickle.Unpickler):
    def __init__(self, file: IO[bytes], source: str) -> None:
        super().__init__(file, encoding="latin1")
        self._source = source

    def find_class(self, module: str, name: str) -> Any:
        # Python 2 names (__builtin__.set, ...) -> their Python 3 spelling, as fix_imports does.
        module, name = _compat_pickle.NAME_MAPPING.get((module, name), (module, name))
        module = _compat_pickle.IMPORT_MAPPING.get(module, module)
        if (module, name) in ALLOWED_GLOBALS:
            return super().find_class(module, name)
        raise UnsafePickleError(
            self._source,
            f"pickle asks for global {module}.{name}, which is not allowed (only numpy arrays and builtin containers are)",
        )

    def persistent_load(self, pid: Any) -> Any:
        raise UnsafePickleError(self._source, "pickle uses persistent ids, which are not allowed")


def safe_load(source: str | Path | IO[bytes]) -> Any:
    """Unpickle ``source`` (a path or a binary file object) admitting only numpy and builtin types.

    Args:
        source: path of a pickle file, or an open binary file object.

    Returns:
        The unpickled object (typically a dict of numpy arrays or nested dicts).

    Raises:
        UnsafePickleError: the pickle references any other global (nothing is executed).
        FormatError: the file is truncated or not a pickle.
        SourceNotFoundError: the path does not exist.
    """
    if isinstance(source, (str, Path)):
        path = Path(source)
        if not path.is_file():
            raise SourceNotFoundError(f"{path}: pickle file not found")
        with open(path, "rb") as fh:
            return _load(fh, str(path))
    name = str(getattr(source, "name", "<pickle stream>"))
    return _load(source, name)


def _load(fh: IO[bytes], name: str) -> Any:
    try:
        return _RestrictedUnpickler(fh, name).load()
    except UnsafePickleError:
        raise
    except (
        pickle.UnpicklingError,
        EOFError,
        ValueError,
        TypeError,
        AttributeError,
        IndexError,
        KeyError,
        UnicodeDecodeError,
        MemoryError,
    ) as err:
        raise FormatError(name, f"not a readable pickle ({type(err).__name__}: {err})") from err


def safe_loads(data: bytes, name: str = "<bytes>") -> Any:
    """Like :func:`safe_load` for a pickle held in memory."""
    return _load(io.BytesIO(data), name)
