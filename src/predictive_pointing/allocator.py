"""Keep freed memory in the process (glibc), so that large numpy temporaries do not page-fault.

A minute of the twin is 244k samples per axis, so most temporaries of a stage are 2-32 MB.
glibc serves allocations that large with ``mmap`` and gives them back to the kernel when they
are freed, so every new array faults in fresh, zeroed pages: the tune stage's optimiser (a
closed-loop simulation per evaluation) spent a third of its time there. With a fixed mmap
threshold and a high trim threshold they come from the heap and are reused. Measured on the
default workflow from empty (``docs/measurements/fast_workflow/steps/``, the same thresholds set
through the environment): system CPU 31 s -> 15 s, minor page faults 6.4 M -> 1.3 M, the tune
stage 14 s -> 9 s, every table and array the same to the bit. It changes where memory comes
from, never a number. Constants, not config keys: the CLI sets them before any config is read.
"""

from __future__ import annotations

import os
import platform

#: allocations below this come from the heap (32 MiB: the largest threshold glibc's own dynamic rule reaches)
MMAP_THRESHOLD_BYTES = 32 << 20
#: free memory at the heap's top is returned to the kernel only beyond this
TRIM_THRESHOLD_BYTES = 256 << 20
#: ``mallopt`` parameters (``<malloc.h>``)
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
#: environment variables that set glibc's allocator; where one does, it is left as the user set it
USER_SETTINGS = ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_")


def user_sets_allocator(environ=os.environ) -> bool:
    """True where the environment sets glibc's malloc (:data:`USER_SETTINGS` or a ``glibc.malloc.`` tunable)."""
    return any(environ.get(name) for name in USER_SETTINGS) or "glibc.malloc." in environ.get("GLIBC_TUNABLES", "")


def keep_freed_memory() -> bool:
    """Set glibc's mmap and trim thresholds for this process; True if both took effect.

    False off glibc, where ``ctypes`` or ``mallopt`` is missing, where the environment sets the
    allocator (:func:`user_sets_allocator`), or where glibc refused a value (either is tried).
    """
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc" or user_sets_allocator():
        return False
    try:
        import ctypes

        try:
            libc = ctypes.CDLL("libc.so.6")
        except OSError:
            import ctypes.util

            libc = ctypes.CDLL(ctypes.util.find_library("c"))
        mallopt = libc.mallopt
    except (ImportError, OSError, AttributeError, TypeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    done = [mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES), mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES)]
    return all(done)
