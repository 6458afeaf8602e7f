"""Process-level speed settings: the flush-to-zero mode, the BLAS thread setter, and
process_settings, which the entry points apply."""

import os
import platform
import subprocess
import sys

import numpy as np
import pytest

from aced_cli import nn
from aced_cli.training import runtime
from aced_cli.training.runtime import flush_denormals, get_blas_threads, process_settings, set_blas_threads

SUBNORMAL = np.float32(1e-39)  # below float32's smallest normal, 1.18e-38
SUPPORTED = sys.platform.startswith("linux") and platform.machine().lower() in ("x86_64", "aarch64")


def test_flush_denormals_zeroes_subnormals_inside_and_restores_the_mode():
    x = np.full(8, SUBNORMAL)
    normal = np.float32(1e-30) * np.float32(1e-5)
    assert np.all(x * np.float32(1.0) == SUBNORMAL)
    with flush_denormals() as on:
        assert on == SUPPORTED
        if on:
            assert np.all(x * np.float32(1.0) == 0.0)  # a subnormal input reads as zero
            assert np.float32(1e-30) * np.float32(1e-10) == 0.0  # a subnormal result is flushed
            assert np.float32(1e-30) * np.float32(1e-5) == normal  # normal numbers untouched
    assert np.all(x * np.float32(1.0) == SUBNORMAL)
    assert np.float32(1e-30) * np.float32(1e-10) == np.float32(1e-40)


def test_flush_denormals_restores_the_mode_after_an_exception():
    with pytest.raises(RuntimeError):
        with flush_denormals():
            raise RuntimeError("boom")
    assert np.float32(1e-30) * np.float32(1e-10) == np.float32(1e-40)


@pytest.mark.skipif(not SUPPORTED, reason="flush-to-zero is set on Linux x86-64 and AArch64 only")
def test_adam_moments_of_a_dead_unit_reach_zero_instead_of_lingering_subnormal():
    """A zero gradient makes m decay by 0.9 per step: flushed, it never enters the subnormal range."""
    params = {"w": np.ones(4, np.float32)}
    opt = nn.Adam(params)
    opt.step(params, {"w": np.full(4, 1e-3, np.float32)})
    zero = {"w": np.zeros(4, np.float32)}
    with flush_denormals():
        for _ in range(900):
            opt.step(params, zero)
    m = opt.m["w"]
    assert np.all((m == 0) | (np.abs(m) >= np.finfo(np.float32).tiny))
    plain = nn.Adam(params)
    plain.step(params, {"w": np.full(4, 1e-3, np.float32)})
    for _ in range(900):
        plain.step(params, zero)
    assert np.all((plain.m["w"] != 0) & (np.abs(plain.m["w"]) < np.finfo(np.float32).tiny))  # without it


def test_blas_threads_can_be_set_and_read_back():
    before = get_blas_threads()
    if before is None:
        pytest.skip("no OpenBLAS found in this process")
    try:
        assert set_blas_threads(2) and get_blas_threads() == 2
        assert set_blas_threads(1) and get_blas_threads() == 1
    finally:
        set_blas_threads(before)


def test_process_settings_set_the_threads_for_the_process_and_flush_within_the_block():
    before = get_blas_threads()
    try:
        with process_settings(threads=2):
            assert before is None or get_blas_threads() == 2
            assert (np.float32(1e-30) * np.float32(1e-10) == 0.0) == SUPPORTED
        assert np.float32(1e-30) * np.float32(1e-10) == np.float32(1e-40)  # the caller's mode is back
        assert before is None or get_blas_threads() == 2  # the threads stay set
    finally:
        if before is not None:
            set_blas_threads(before)


def _sweep_dry_run(tmp_path, **env):
    """``aced sweep --dry-run`` in a process of its own, with ``env`` added to its environment: what the
    variables do is decided as the package loads."""
    args = ["sweep", "--envs", "Pendulum-v1", "--variants", "sac", "--seeds", "1", "--dry-run"]
    return subprocess.run(
        [sys.executable, "-m", "aced_cli", *args, "--out", str(tmp_path / "sw")],
        env={**os.environ, "ACED_NUMBA": "0", **env},
        capture_output=True,
        text=True,
        timeout=300,
    )


X86 = platform.machine().lower() in ("x86_64", "amd64")


@pytest.mark.skipif(not X86, reason="OPENBLAS_CORETYPE's names are of x86-64 kernel sets")
def test_an_openblas_coretype_openblas_does_not_know_is_said(tmp_path):
    proc = _sweep_dry_run(tmp_path, OPENBLAS_CORETYPE="Bogus")
    assert proc.returncode == 0 and "Pendulum-v1/sac/s0" in proc.stdout
    assert proc.stderr == (
        "aced: warning: OPENBLAS_CORETYPE=Bogus names no kernel set of OpenBLAS (such as Nehalem, Sandybridge, "
        "Haswell, Zen, SkylakeX, Cooperlake): it runs its own pick\n"
    )
    assert _sweep_dry_run(tmp_path, OPENBLAS_CORETYPE="haswell").stderr == ""  # OpenBLAS takes any case


LACKED = [k for k in runtime.KERNEL_NEEDS if k not in runtime.kernels_this_cpu_runs(runtime.cpu_flags() or set())]


@pytest.mark.skipif(not X86 or runtime.cpu_flags() is None or not LACKED, reason="needs a set this CPU lacks")
def test_a_kernel_set_this_cpu_cannot_run_is_left_out_and_said_instead_of_a_sigill(tmp_path):
    """Before, the process died of SIGILL at ged.py's import, with no word (AVX-512 sets on an AVX2 CPU)."""
    name = LACKED[-1]
    proc = _sweep_dry_run(tmp_path, OPENBLAS_CORETYPE=name)
    assert proc.returncode == 0 and "Pendulum-v1/sac/s0" in proc.stdout
    runs = runtime.kernels_this_cpu_runs(runtime.cpu_flags())
    assert proc.stderr.startswith(f"aced: warning: OPENBLAS_CORETYPE={name} needs ")
    assert proc.stderr.endswith(
        f", which this CPU lacks (it runs {', '.join(runs[:-1])} and {runs[-1]}: aced bench --blas-kernels): "
        "left out, so OpenBLAS runs its own pick\n"
    )
    assert proc.stderr.count("\n") == 1
    # a program that loaded NumPy first has OpenBLAS running the set already: an error to read, not a SIGILL
    code = "import numpy, aced_cli"
    lib = subprocess.run(
        [sys.executable, "-c", code], env={**os.environ, "OPENBLAS_CORETYPE": name}, capture_output=True, text=True
    )
    assert lib.returncode == 1
    assert (
        lib.stderr.strip()
        .splitlines()[-1]
        .startswith(f"aced_cli.training.runtime.KernelSetError: OPENBLAS_CORETYPE={name} needs ")
    )
