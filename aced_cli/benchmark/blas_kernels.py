"""``aced bench --blas-kernels``: which of OpenBLAS's x86-64 kernels runs this machine's update fastest.

OpenBLAS picks its kernels by the CPU it finds; ``OPENBLAS_CORETYPE`` makes it run others. On some
hosts this project ran on, the pick was not the fastest for the update's small matrices at one
thread (docs/performance.md has the measurements: its 2026-12-17 sections on an Intel Xeon with
AVX-512 and on an AMD EPYC host, and which kernel set was faster on each). The
variable is read once, when the library loads, so each kernel is timed in a process of its own
(``probe``); one whose instructions the CPU lacks is reported from there (aced_cli leaves out, as it
loads, a set ``runtime.KERNEL_NEEDS`` says this CPU cannot run; any other dies of SIGILL there, not
here). What is timed is the matmul ceiling of the default update (``bench.matmul_ceiling``: its
matmuls alone, at its shapes and layouts), the best of ``rounds`` rounds that visit every kernel in
turn. Names that run the same kernels (OpenBLAS says which it runs) share one figure.
"""

from __future__ import annotations

import json
import os
import platform
import signal
import subprocess
import sys

from ..errors import UserError

# x86-64 kernels of OpenBLAS's DYNAMIC_ARCH builds, oldest first: a name the build lacks runs another
# kernel (the probe reports which), one the CPU cannot run dies of SIGILL
CANDIDATES = ("Nehalem", "Sandybridge", "Haswell", "Zen", "SkylakeX", "Cooperlake", "SapphireRapids")
DEFAULT = "OpenBLAS's pick"  # OPENBLAS_CORETYPE unset
AS_FAST = 0.97  # a kernel must take less than this fraction of the pick's time to be worth naming


def probe(obs_dim: int, act_dim: int, repeats: int) -> dict:
    """In the process of one kernel: the kernels OpenBLAS runs and the seconds of the update's matmuls."""
    from ..training.config import TrainConfig
    from ..training.runtime import kernels_left_out, machine
    from .bench import matmul_ceiling

    lacks = kernels_left_out()
    if lacks is not None:  # aced_cli took OPENBLAS_CORETYPE out as it loaded: the set would die of SIGILL here
        return {"error": f"needs {lacks}, which this CPU lacks (SIGILL)"}
    seconds = matmul_ceiling(TrainConfig(), obs_dim, act_dim, repeats=repeats)["seconds"]
    return {"ran": machine()["blas_kernels"], "seconds": seconds}


def _child(name: str | None, threads: int, obs_dim: int, act_dim: int, repeats: int) -> dict:
    env = dict(os.environ)
    env.pop("OPENBLAS_CORETYPE", None)
    if name is not None:
        env["OPENBLAS_CORETYPE"] = name
    if threads:
        env["OPENBLAS_NUM_THREADS"] = str(threads)
    code = (
        "import json, sys; from aced_cli.benchmark.blas_kernels import probe; "
        "print(json.dumps(probe(*map(int, sys.argv[1:]))))"
    )
    args = [sys.executable, "-c", code, str(obs_dim), str(act_dim), str(repeats)]
    try:
        proc = subprocess.run(args, env=env, capture_output=True, text=True, timeout=600)
    except subprocess.TimeoutExpired:
        return {"error": "no result within 10 minutes"}
    if proc.returncode < 0:
        sig = signal.Signals(-proc.returncode).name if -proc.returncode in signal.valid_signals() else "a signal"
        why = "an instruction this CPU lacks" if sig == "SIGILL" else "killed"
        return {"error": f"stopped by {sig} ({why})"}
    if proc.returncode != 0:
        lines = proc.stderr.strip().splitlines()
        return {"error": lines[-1] if lines else f"exit code {proc.returncode}"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def compare(env_id: str, threads: int = 1, rounds: int = 3, repeats: int = 20, progress=None) -> dict:
    """The matmul time of the default update on ``env_id``'s shapes under each kernel, relative to
    OpenBLAS's pick, with ``threads`` BLAS threads (0: the library's default), and the one to use."""
    from ..training.envs import make_env, space_signature
    from ..training.runtime import get_blas_threads

    if get_blas_threads() is None:
        raise UserError("--blas-kernels compares OpenBLAS's kernels, and this NumPy's BLAS is not OpenBLAS")
    if platform.machine().lower() not in ("x86_64", "amd64"):
        raise UserError(f"--blas-kernels compares OpenBLAS's x86-64 kernels; this machine is {platform.machine()}")
    spaces = space_signature(make_env(env_id))
    names = (None, *CANDIDATES)
    found: dict[str | None, dict] = {}
    for r in range(rounds):
        for name in names:
            if "error" in found.get(name, {}):
                continue  # it will not run in a later round either
            if progress is not None:
                progress(f"round {r + 1} of {rounds}: {name or DEFAULT}")
            got = _child(name, threads, spaces["obs_dim"], spaces["act_dim"], repeats)
            best = found.get(name)
            if best is None or "error" in got or got["seconds"] < best["seconds"]:
                found[name] = got
    if "error" in found[None]:
        raise UserError(f"the update's matmuls did not run even with OpenBLAS's own kernels: {found[None]['error']}")
    # names that run the same kernels (Cooperlake running SkylakeX's where the build has no Cooperlake) are
    # the same code: one figure each, the best of all their runs, so that noise never ranks a kernel above itself
    best: dict[str, float] = {}
    for got in found.values():
        if "seconds" in got:
            best[got["ran"]] = min(got["seconds"], best.get(got["ran"], float("inf")))
    pick = found[None]["ran"]
    rows = []
    for name, got in found.items():
        row = {"kernels": name or DEFAULT, **got}
        if "seconds" in got:
            row.update(seconds=best[got["ran"]], vs_pick=best[got["ran"]] / best[pick])
        rows.append(row)
    fastest = min(best, key=best.get)
    use = fastest if fastest != pick and best[fastest] / best[pick] < AS_FAST else None
    return {
        "env": env_id,
        "obs_dim": spaces["obs_dim"],
        "act_dim": spaces["act_dim"],
        "blas_threads": threads or "the library's default",
        "pick": pick,
        "kernels": rows,
        "use": use,
    }


def advice(results: dict) -> str:
    """One sentence: the kernels to set, or to leave OpenBLAS's pick alone."""
    pick = results["pick"]
    if results["use"] is None:
        return f"OpenBLAS's own pick ({pick}) is as fast as any here: leave OPENBLAS_CORETYPE unset."
    row = next(row for row in results["kernels"] if row.get("ran") == results["use"])
    return (
        f"{results['use']} takes {row['vs_pick']:.2f}x the time of OpenBLAS's pick ({pick}): run "
        f"OPENBLAS_CORETYPE={results['use']} aced train ... (or aced sweep ...) on this machine."
    )


def runs_here(results: dict) -> str:
    """One sentence: the kernel sets timed that this CPU runs, and those it cannot."""
    named = [row for row in results["kernels"] if row["kernels"] != DEFAULT]
    good = [row["kernels"] for row in named if "error" not in row]
    bad = [row["kernels"] for row in named if "error" in row]
    if not bad:
        return f"This CPU runs every kernel set timed ({', '.join(good) or 'only its own pick'})."
    return f"This CPU runs the kernel sets {', '.join(good) or 'none'}, not {', '.join(bad)}."


def table(results: dict):
    from rich.table import Table

    t = Table(
        title=f"aced bench --blas-kernels: the default update's matmuls on {results['env']} "
        f"({results['obs_dim']} obs, {results['act_dim']} actions), BLAS threads {results['blas_threads']}"
    )
    for col in ("OPENBLAS_CORETYPE", "runs", "ms per update", "vs the pick"):
        t.add_column(col, justify="left" if col in ("OPENBLAS_CORETYPE", "runs") else "right")
    for row in results["kernels"]:
        if "error" in row:
            t.add_row(row["kernels"], row["error"], "-", "-")
        else:
            ran = row["ran"] if row["ran"] == row["kernels"] or row["kernels"] == DEFAULT else f"{row['ran']} instead"
            t.add_row(row["kernels"], ran, f"{row['seconds'] * 1e3:.2f}", f"{row['vs_pick']:.2f}x")
    return t
