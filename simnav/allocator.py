"""Keep freed memory in the process for reuse, so per-frame tensors are not page-faulted back in every frame.

The network allocates and frees the same few-MB tensors every frame (its feature maps, the lifted volume). With
glibc's default, adaptive thresholds some of them are handed back to the OS on free (munmap, or a trim of the
heap top) and page-faulted back in on the next frame, which showed as a slower features stage on the project
machine (`benchmarks/perception.py`, the stage table; the same effect as running with MALLOC_MMAP_THRESHOLD_ and
MALLOC_TRIM_THRESHOLD_ set). The price is that the process keeps its peak heap: freed memory is reused, not
returned.

Only glibc has `mallopt`; elsewhere this does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools

#: mallopt parameters (glibc malloc.h).
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
#: Blocks up to this size come from the heap, not their own mmap; glibc's maximum on 64-bit (bytes).
MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024
#: Free memory at the heap top is returned to the OS only beyond this (bytes).
TRIM_THRESHOLD_BYTES = 1024 * 1024 * 1024


@functools.cache
def keep_freed_memory() -> bool:
    """Set glibc's mmap and trim thresholds so per-frame tensors are reused, once per process.

    Returns:
        True when both thresholds were set (glibc), False where the C library has no `mallopt`.
    """
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        mallopt = ctypes.CDLL(name).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)) and bool(mallopt(_M_TRIM_THRESHOLD,
                                                                                  TRIM_THRESHOLD_BYTES))
