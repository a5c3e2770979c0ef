"""Give memory the allocator keeps after a burst of large temporaries back to the system.

glibc serves allocations between 128 KiB and 32 MiB from its heap once a large block has been freed
(its mmap threshold adapts upwards), and a freed heap block stays in the process. A window of sampling
allocates and frees hundreds of MiB of such blocks (the speech encoder's activations, the denoiser's
per-step tensors), so without a trim the resident memory of a long clip carries one window's garbage
beside its result (about 200 MiB at BIWI size, 30 s windows). ``malloc_trim`` returns the free pages
(a few ms); on other C libraries this is a no-op.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys
from functools import lru_cache


@lru_cache(maxsize=1)
def _malloc_trim():
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        trim = libc.malloc_trim  # glibc only (musl has none)
    except (OSError, AttributeError):
        return None
    trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
    return trim


def release_free_memory() -> bool:
    """Return freed heap pages to the system; False where the C library cannot."""
    trim = _malloc_trim()
    if trim is None:
        return False
    trim(0)
    return True
