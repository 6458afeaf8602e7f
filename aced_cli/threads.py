"""Setting the number of BLAS threads at run time (the OpenBLAS that NumPy loaded).

Environment variables only work before NumPy is imported; this calls the library's
own setter through ctypes, as threadpoolctl does, without the extra dependency.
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
