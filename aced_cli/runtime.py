"""Process-level speed settings: BLAS threads and the C allocator.

Environment variables only work before NumPy is imported; these call the libraries'
own setters through ctypes (as threadpoolctl does for BLAS), without extra dependencies.
"""

from __future__ import annotations

import ctypes
import re

_SETTERS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
            "openblas_set_num_threads64_", "openblas_set_num_threads")
_GETTERS = ("scipy_openblas_get_num_threads64_", "scipy_openblas_get_num_threads",
            "openblas_get_num_threads64_", "openblas_get_num_threads")


def _openblas_libs() -> list[ctypes.CDLL]:
    import numpy  # noqa: F401  (loads the BLAS)

    try:
        maps = open("/proc/self/maps").read()
    except OSError:
        return []
    paths = sorted(set(re.findall(r"(/\S*openblas\S*\.so\S*)", maps)))
    return [ctypes.CDLL(p) for p in paths]


def set_blas_threads(n: int) -> bool:
    """Use n BLAS threads; returns False where the BLAS cannot be found or set."""
    done = False
    for lib in _openblas_libs():
        for name in _SETTERS:
            setter = getattr(lib, name, None)
            if setter is not None:
                setter(ctypes.c_int(int(n)))
                done = True
                break
    return done


def get_blas_threads() -> int | None:
    for lib in _openblas_libs():
        for name in _GETTERS:
            getter = getattr(lib, name, None)
            if getter is not None:
                getter.restype = ctypes.c_int
                return int(getter())
    return None


_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameter numbers (malloc.h)


def keep_freed_memory(limit_bytes: int = 1 << 30) -> bool:
    """Make glibc's malloc keep freed blocks below ``limit_bytes`` for reuse.

    Every update allocates and frees arrays of 0.1-2 MB (activations, gradients). By
    default glibc serves such blocks with mmap or returns them to the OS when freed,
    so each update page-faults its working set in again: about a third of a critic
    forward pass. With both thresholds raised, the freed blocks are reused at once.
    Returns False where the C library is not glibc.
    """
    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    limit = min(int(limit_bytes), 2**31 - 1)
    return bool(mallopt(_M_MMAP_THRESHOLD, limit)) and bool(mallopt(_M_TRIM_THRESHOLD, limit))
