"""The one guard every write path puts before its output: no NaN or Inf leaves fdtools.

The store writer, every export format, ``retarget apply``, sampling and evaluation call
:func:`require_finite` on what they are about to write or score, so a diverged checkpoint or an
overflowing retarget map stops with one line naming the values instead of a file full of ``nan``.
"""

from __future__ import annotations

import numpy as np

from fdtools.errors import NonFiniteError


def require_finite(what: str, values: object) -> None:
    """NonFiniteError naming ``what`` (and the first bad frame/channel) when ``values`` hold NaN or Inf."""
    array = np.asarray(values)
    if not np.issubdtype(array.dtype, np.floating) and not np.issubdtype(array.dtype, np.complexfloating):
        return
    finite = np.isfinite(array)
    if finite.all():
        return
    bad = int(finite.size - np.count_nonzero(finite))
    first = np.unravel_index(int(np.argmin(finite.reshape(-1))), array.shape) if array.ndim else ()
    where = ""
    if array.ndim == 2:
        where = f", first at frame {first[0]}, channel {first[1]}"
    elif array.ndim >= 1:
        where = f", first at index {tuple(int(i) for i in first) if array.ndim > 1 else int(first[0])}"
    raise NonFiniteError(f"{what}: {bad} NaN/Inf value(s) of {array.size}{where}; refusing to write or score them")
