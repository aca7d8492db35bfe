"""How long-running processes of the pipeline keep the memory they free.

glibc returns the top of its heap to the kernel whenever more than its trim threshold
(128 KiB, or twice the largest freed mmap chunk) lies free there, and maps every block
above its mmap threshold afresh. A process that builds and frees arrays of a few
megabytes per call, as ``score_mesh`` does (about 10 MB at its peak on a 1000-vertex mesh
at scale 1, the winding paths' rows), then takes a page fault for every 4 KiB page it
touches on every call: measured on the 2-core machine of the README, about 1,280 faults
and 4 ms of a 22 ms call (benchmarks/bench_page_faults.py).

:func:`keep_freed_memory` sets both thresholds once per process, so that freed memory
stays mapped and is reused: the pipeline's workers call it as they start, and the
benchmark as the pipeline does. It changes no result, only where the bytes come from.
"""

from __future__ import annotations

import ctypes
import ctypes.util

# mallopt(3) parameters (malloc.h)
M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
# Free heap kept at its top before glibc returns it, and the block size above which it
# maps a block of its own: 256 MiB and 32 MiB (glibc's largest mmap threshold on 64-bit).
TRIM_BYTES = 256 * 2**20
MMAP_BYTES = 32 * 2**20


def keep_freed_memory() -> bool:
    """Raise glibc's trim and mmap thresholds for this process (see the module doc).

    Returns True when both were set, False where the C library is not glibc (macOS,
    musl): nothing changes there."""
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name or None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_BYTES)) and bool(mallopt(M_TRIM_THRESHOLD, TRIM_BYTES))
