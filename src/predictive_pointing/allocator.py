"""Keep freed memory in the process (glibc), so that large numpy temporaries do not page-fault.

A minute of the twin is 244k samples per axis, so most temporaries of a stage are 2-32 MB.
glibc serves allocations that large with ``mmap`` and gives them back to the kernel when they
are freed, so every new array faults in fresh, zeroed pages: the tune stage's optimiser (a
closed-loop simulation per evaluation) spent a third of its time there. With a fixed mmap
threshold (glibc's largest, 32 MiB) and a high trim threshold they come from the heap and are
reused. Measured on the default workflow from empty: system CPU 31 s -> 15 s, the tune stage
14 s -> 9 s, every table and array the same to the bit
(``docs/measurements/fast_workflow/README.md``). It changes where memory comes from, never a number.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import platform

#: allocations below this come from the heap (glibc's upper limit for the threshold on 64-bit)
MMAP_THRESHOLD_BYTES = 32 << 20
#: free memory at the heap's top is returned to the kernel only beyond this
TRIM_THRESHOLD_BYTES = 256 << 20
#: ``mallopt`` parameters (``<malloc.h>``)
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
#: where a user sets the allocator's behaviour themselves; then it is left as they set it
USER_SETTINGS = ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "GLIBC_TUNABLES")


def keep_freed_memory() -> bool:
    """Set glibc's mmap and trim thresholds for this process; True if both were set.

    False (nothing changed) off glibc, or where the environment sets the allocator
    (:data:`USER_SETTINGS`).
    """
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    if any(os.environ.get(name) for name in USER_SETTINGS):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)) and bool(mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES))
