"""The C allocator's trimming, for CPU adapters (lavapipe / llvmpipe).

A CPU adapter's "GPU memory" is this process's heap: lavapipe's submitting thread allocates its vertex and binning
buffers from it every frame and frees them after. glibc gives a thread arena's free top back to the operating
system once it exceeds ``M_TRIM_THRESHOLD`` (128 KiB by default), so every frame the same memory was returned and
faulted in again, page by page: measured with ``benchmarks/perf_profile.py`` on the matched scene, 1.3-1.8 ms of
kernel time a frame in that thread at N=100 and 18-20 ms at N=1000 (a fifth of the shadow-free frame), which runs
serially with the rasterizer. Raising the threshold to ``RETAINED_BYTES`` keeps up to that much free memory per
arena in the process instead: the kernel time fell to under 1 ms at N=1000.

Setting one threshold stops glibc adjusting the other (``M_MMAP_THRESHOLD``, above which a block is mapped on its
own and unmapped when freed) as it goes, so that one is set too: the two are set to the values glibc's own
adjustment ends at (``mmap_threshold`` 32 MiB, its largest on 64-bit systems, ``trim_threshold`` twice that), so a
frame's large blocks (a 4K read-back image is 33 MB) do not become fresh mappings each frame either.

This is process-wide, so it is done only for CPU adapters, only under glibc, and never over the user's own
setting: if ``MALLOC_TRIM_THRESHOLD_`` or ``MALLOC_MMAP_THRESHOLD_`` is in the environment (glibc's own variables;
``MALLOC_TRIM_THRESHOLD_=131072`` restores glibc's default trimming) neither is touched.
"""

from __future__ import annotations

import ctypes
import os
import sys

__all__ = ["MAPPED_BYTES", "RETAINED_BYTES", "retain_freed_memory"]

M_TRIM_THRESHOLD = -1  # glibc <malloc.h>
M_MMAP_THRESHOLD = -3
MAPPED_BYTES = 32 << 20  # blocks at least this large are mapped on their own (glibc's largest dynamic value)
RETAINED_BYTES = 2 * MAPPED_BYTES  # the free memory an arena may keep, bytes
_applied: bool | None = None


def _glibc():
    """The process's C library if it is glibc (``gnu_get_libc_version`` exists), else None."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(None)
        libc.gnu_get_libc_version.restype = ctypes.c_char_p
        libc.gnu_get_libc_version()
        return libc
    except (OSError, AttributeError):
        return None


def retain_freed_memory() -> bool:
    """Set glibc's ``M_MMAP_THRESHOLD`` and ``M_TRIM_THRESHOLD`` to ``MAPPED_BYTES`` and ``RETAINED_BYTES`` once per
    process (later calls return the first outcome). False where it does not apply: not glibc, or either threshold
    set in the environment."""
    global _applied
    if _applied is not None:
        return _applied
    users = any(v in os.environ for v in ("MALLOC_TRIM_THRESHOLD_", "MALLOC_MMAP_THRESHOLD_"))
    libc = None if users else _glibc()
    _applied = bool(libc is not None and libc.mallopt(M_MMAP_THRESHOLD, MAPPED_BYTES) == 1
                    and libc.mallopt(M_TRIM_THRESHOLD, RETAINED_BYTES) == 1)
    return _applied
