"""Returning freed heap memory between sampling windows: harmless everywhere, effective on glibc."""

from __future__ import annotations

import subprocess
import sys

import pytest

from fdtools.sample import heap


def test_release_is_a_clean_no_op_without_glibc(monkeypatch):
    heap._malloc_trim.cache_clear()
    monkeypatch.setattr(sys, "platform", "darwin")
    try:
        assert heap.release_free_memory() is False
    finally:
        heap._malloc_trim.cache_clear()


FREED_BLOCKS_COME_BACK = """
import ctypes
from fdtools.sample import heap

def rss_kib():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1])

libc = ctypes.CDLL("libc.so.6")
libc.malloc.restype, libc.malloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t]
libc.free.argtypes = [ctypes.c_void_p]
assert libc.mallopt(-3, 2 << 20) == 1  # M_MMAP_THRESHOLD: 1 MiB blocks come from the heap, as once glibc's threshold has grown
blocks = [libc.malloc(1 << 20) for _ in range(256)]
for b in blocks:
    ctypes.memset(b, 1, 1 << 20)  # touched: resident
keeper = libc.malloc(1 << 20)  # above them on the heap, so freeing them cannot simply shrink the heap's top
ctypes.memset(keeper, 1, 1 << 20)
for b in blocks:
    libc.free(b)
before = rss_kib()
assert heap.release_free_memory() is True
after = rss_kib()
print(before - after)
"""


@pytest.mark.skipif(heap._malloc_trim() is None, reason="needs glibc's malloc_trim")
def test_freed_heap_blocks_go_back_to_the_system():
    # in a child process: the allocator setting it needs must not change this test process
    done = subprocess.run([sys.executable, "-c", FREED_BLOCKS_COME_BACK], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert int(done.stdout.split()[-1]) > 128 << 10  # KiB: most of the 256 MiB freed comes back
