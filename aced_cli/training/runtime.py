"""Process-level speed settings: BLAS threads, the C allocator and flush-to-zero.

The entry points that train (``aced train``, ``aced bench``) apply the process-wide ones (threads,
allocator) with ``process_settings``; the library never changes them. Flush-to-zero is a mode of
the calling thread, which the training loop sets around itself (``Trainer.run``), since it decides
the numbers a run computes. Environment variables only work before NumPy is imported; these
call the libraries' own setters through ctypes (as threadpoolctl does for BLAS), without extra
dependencies. The floating-point mode is set through the C library's fenv functions the same way.
The variables that choose what computes (OPENBLAS_CORETYPE, OpenBLAS's kernel set; ACED_NUMBA, the fast
loops of ``aced_cli/fast.py``) are checked here too: a command warns of a value that does not do what it
says (``check_environment``).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import platform
import re
import sys

from ..errors import AcedError

_SETTERS = (
    "scipy_openblas_set_num_threads64_",
    "scipy_openblas_set_num_threads",
    "openblas_set_num_threads64_",
    "openblas_set_num_threads",
)
_GETTERS = (
    "scipy_openblas_get_num_threads64_",
    "scipy_openblas_get_num_threads",
    "openblas_get_num_threads64_",
    "openblas_get_num_threads",
)
_CORENAMES = (
    "scipy_openblas_get_corename64_",
    "scipy_openblas_get_corename",
    "openblas_get_corename64_",
    "openblas_get_corename",
)
_CONFIGS = (
    "scipy_openblas_get_config64_",
    "scipy_openblas_get_config",
    "openblas_get_config64_",
    "openblas_get_config",
)


# OpenBLAS's x86-64 kernel sets: the names OPENBLAS_CORETYPE takes, in any case (its driver/others/dynamic.c).
# OpenBLAS reads the variable once, as NumPy loads it, and runs its own pick for a name it does not know.
KERNEL_SETS = (
    "Katmai", "Coppermine", "Northwood", "Prescott", "Banias", "Atom", "Core2", "Penryn", "Dunnington",
    "Nehalem", "Athlon", "Opteron", "Opteron_SSE3", "Barcelona", "Nano", "Sandybridge", "Bobcat", "Bulldozer",
    "Piledriver", "Haswell", "Steamroller", "Excavator", "Zen", "SkylakeX", "Cooperlake", "SapphireRapids",
)  # fmt: skip
# The instructions (as /proc/cpuinfo names them) that the float32 products of the sets ``aced bench
# --blas-kernels`` times need: on a CPU without them the first product stops the process with SIGILL
# (SkylakeX and Cooperlake on an AMD EPYC with AVX2: docs/performance.md). SapphireRapids is left out: the
# OpenBLAS of NumPy 2.4 does not take the name and runs its own pick.
KERNEL_NEEDS = {
    "Nehalem": ("sse4_2",),
    "Sandybridge": ("avx",),
    "Haswell": ("avx2", "fma"),
    "Zen": ("avx2", "fma"),
    "SkylakeX": ("avx512f",),
    "Cooperlake": ("avx512f",),
}
_INSTRUCTIONS = {"sse4_2": "SSE4.2", "avx": "AVX", "avx2": "AVX2", "fma": "FMA", "avx512f": "AVX-512"}


class KernelSetError(AcedError, ValueError):
    """An OPENBLAS_CORETYPE this CPU cannot run, found once NumPy has loaded it, with one sentence saying why."""


def cpu_flags() -> set[str] | None:
    """The instruction sets the CPU reports (/proc/cpuinfo's flags), None where the OS does not say."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key.strip() == "flags":
                    return set(value.split())
    except OSError:
        pass
    return None


def kernels_this_cpu_runs(flags: set[str]) -> list[str]:
    """Of the kernel sets whose instructions are known (``KERNEL_NEEDS``), those this CPU has all of."""
    return [name for name, needs in KERNEL_NEEDS.items() if flags.issuperset(needs)]


def _x86() -> bool:
    return platform.machine().lower() in ("x86_64", "amd64")


def _lacking(value: str) -> tuple[str, set[str]] | None:
    """The instructions this CPU lacks (as a reader names them: "AVX-512") of the kernel set ``value``
    names, with the CPU's flags; None where it has them, or where nobody here knows."""
    name = next((k for k in KERNEL_NEEDS if k.lower() == value.strip().lower()), None)
    flags = cpu_flags() if name is not None and _x86() else None
    if flags is None or flags.issuperset(KERNEL_NEEDS[name]):
        return None
    return " and ".join(_INSTRUCTIONS[f] for f in KERNEL_NEEDS[name] if f not in flags), flags


def _cannot_run(value: str, lacks: str, flags: set[str]) -> str:
    """The sentence for an OPENBLAS_CORETYPE whose instructions ``lacks`` this CPU lacks, naming those it runs."""
    runs = kernels_this_cpu_runs(flags) or ["none of them"]
    shown = ", ".join(runs[:-1]) + " and " + runs[-1] if len(runs) > 1 else runs[0]
    return f"OPENBLAS_CORETYPE={value} needs {lacks}, which this CPU lacks (it runs {shown}: aced bench --blas-kernels)"


_left_out: dict[str, tuple[str, set[str]]] = {}  # the OPENBLAS_CORETYPE taken out at import: what the CPU lacks


def leave_out_unrunnable_kernels() -> None:
    """Take an OPENBLAS_CORETYPE this CPU cannot run out of the environment before NumPy loads OpenBLAS, so
    that OpenBLAS runs its own pick instead of stopping the process with SIGILL at its first product
    (ged.py makes one at import); ``check_environment`` says so when a command starts. Run by
    ``aced_cli/__init__.py``; where NumPy has loaded OpenBLAS already, a KernelSetError instead."""
    value = os.environ.get("OPENBLAS_CORETYPE", "")
    lacking = _lacking(value) if value else None
    if lacking is None:
        return
    if "numpy" in sys.modules:
        raise KernelSetError(f"{_cannot_run(value, *lacking)}: unset it before the process starts")
    del os.environ["OPENBLAS_CORETYPE"]
    _left_out[value] = lacking


def kernels_left_out() -> str | None:
    """The instructions this CPU lacks of the OPENBLAS_CORETYPE taken out at import, if one was."""
    return next((lacks for lacks, _ in _left_out.values()), None)


def check_environment() -> None:
    """Warn of the environment variables aced reads (OPENBLAS_CORETYPE, ACED_NUMBA) set to a value that does
    not do what it says; ``aced`` calls it as any command starts."""
    from .. import fast
    from ..errors import warn

    for value, lacking in _left_out.items():
        warn(f"{_cannot_run(value, *lacking)}: left out, so OpenBLAS runs its own pick")
    value = os.environ.get("OPENBLAS_CORETYPE", "").strip()
    if value and _x86() and value.lower() not in {k.lower() for k in KERNEL_SETS}:
        warn(
            f"OPENBLAS_CORETYPE={value} names no kernel set of OpenBLAS (such as {', '.join(KERNEL_NEEDS)}): "
            "it runs its own pick"
        )
    why = fast.switch_problem()
    if why is not None:
        warn(why)


def _openblas_libs() -> list[ctypes.CDLL]:
    import numpy  # noqa: F401  (loads the BLAS)

    try:
        with open("/proc/self/maps") as f:
            maps = f.read()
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


def _blas_call(names: tuple[str, ...], restype):
    """The first of ``names`` that the loaded OpenBLAS exports, called without arguments (None if none is)."""
    for lib in _openblas_libs():
        for name in names:
            function = getattr(lib, name, None)
            if function is not None:
                function.restype = restype
                return function()
    return None


def get_blas_threads() -> int | None:
    threads = _blas_call(_GETTERS, ctypes.c_int)
    return None if threads is None else int(threads)


_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameter numbers (malloc.h)


def keep_freed_memory(limit_bytes: int = 1 << 30) -> bool:
    """Make glibc's malloc keep freed blocks below ``limit_bytes`` for reuse.

    Every update allocates and frees arrays of 0.1-2 MB (activations, gradients). By
    default glibc serves such blocks with mmap or returns them to the OS when freed,
    so each update page-faults its working set in again; with both thresholds raised,
    the freed blocks are reused at once (docs/performance.md has the measurement).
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


# Where the flush-to-zero bits live in the C library's fenv_t, by machine (Linux: glibc and
# musl share these layouts): (index of the 32-bit word in fenv_t, bits to set, fenv_t words).
# x86-64: MXCSR, the last word after the 28-byte x87 part; FTZ (bit 15) flushes subnormal
# results to zero, DAZ (bit 6) reads subnormal inputs as zero. AArch64: FPCR's FZ (bit 24).
_FTZ_BITS = {"x86_64": (7, 0x8040, 8), "aarch64": (0, 1 << 24, 2)}


@contextlib.contextmanager
def flush_denormals():
    """Within the block, the calling thread computes with subnormal floats flushed to zero.

    Adam's first moment of a weight whose gradient stays zero (a dead ReLU unit) decays
    by 0.9 per step and spends many steps in float32's subnormal range (below 1.2e-38)
    on its way to zero; the second moment does the same later. Subnormal arithmetic is
    microcoded on x86, far slower than the normal kind (docs/performance.md). Flushing
    them to zero changes nothing the training can see; PyTorch's ``set_flush_denormal``
    and XLA on CPU do the same. Yields whether the mode could be set (Linux on x86-64 or
    AArch64); the previous mode is restored on exit.
    """
    layout = _FTZ_BITS.get(platform.machine().lower()) if sys.platform.startswith("linux") else None
    libc = None
    if layout is not None:
        try:
            libc = ctypes.CDLL(None)
            libc.fegetenv, libc.fesetenv  # noqa: B018  (both must exist)
        except (OSError, AttributeError):
            libc = None
    if libc is None:
        yield False
        return
    word, bits, size = layout
    saved = (ctypes.c_uint32 * size)()
    if libc.fegetenv(saved) != 0:
        yield False
        return
    flushed = (ctypes.c_uint32 * size)(*saved)
    flushed[word] |= bits
    check = (ctypes.c_uint32 * size)()
    ok = libc.fesetenv(flushed) == 0 and libc.fegetenv(check) == 0 and check[word] & bits == bits
    try:
        yield ok
    finally:
        libc.fesetenv(saved)


@contextlib.contextmanager
def process_settings(threads: int = 0):
    """The speed settings of a command that trains, applied at its entry point, not by the library.

    ``threads`` BLAS threads (0: the library's default) and glibc keeping freed blocks for reuse
    (``keep_freed_memory``) stay set for the rest of the process; subnormal floats are flushed to
    zero in the calling thread within the block only (``flush_denormals``: the bench's updates run
    outside a training loop), so a caller such as a test session gets its own mode back.
    The thread count is checked here, where every command's count reaches the BLAS library.
    """
    # here, not above: this module loads before NumPy (aced_cli/__init__.py), config.py after it (it
    # imports agent/, which loads NumPy)
    from .config import check_threads

    check_threads(threads)
    if threads:
        set_blas_threads(threads)
    keep_freed_memory()
    with flush_denormals():
        yield


def library_versions() -> dict[str, str]:
    """The versions of aced-cli, Python and the libraries this process computes with, and what runs the
    elementwise passes (``fast.backend()``: numba's fast loops or NumPy): what a run folder and a checkpoint
    record beside the settings."""
    from importlib import metadata

    from .. import __version__, fast

    versions = {"aced-cli": __version__, "python": platform.python_version()}
    for dist in ("numpy", "gymnasium", "mujoco"):
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[dist] = "not installed"
    versions["kernels"] = fast.backend()  # what ran the elementwise passes (same results either way)
    return versions


def cpu_model() -> str:
    """The CPU's model name as the OS reports it (/proc/cpuinfo on Linux), else the platform's word for it."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key.strip() == "model name" and value.strip():
                    return value.strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def machine() -> dict:
    """What this process computes on: the CPU's model, how many CPUs it may use, the BLAS library and the
    kernels it runs (OpenBLAS picks them by CPU unless OPENBLAS_CORETYPE names them), and its threads.

    A run folder records it beside the versions, and once more from the step where a resume moves the
    run to another machine: a run's hours are those of the machines it ran on (``aced report`` says
    when a cell's hours mix machines). Where the BLAS is not OpenBLAS its fields are None.
    """
    import os

    raw = _blas_call(_CONFIGS, ctypes.c_char_p)
    config = raw.decode(errors="replace").split() if raw else []
    kernels = _blas_call(_CORENAMES, ctypes.c_char_p)
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {
        "cpu": cpu_model(),
        "cpus": cpus,
        "blas": " ".join(config[:2]) if len(config) >= 2 else None,  # "OpenBLAS 0.3.31"
        "blas_kernels": kernels.decode(errors="replace").strip() if kernels else None,
        "blas_threads": get_blas_threads(),
    }
