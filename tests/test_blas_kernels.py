"""aced bench --blas-kernels: each kernel timed in a real process of its own, names that run the same
kernels sharing one figure, a kernel the CPU cannot run reported rather than raised, and the advice."""

import json
import os
import platform
import re

import pytest
from rich.console import Console

from aced_cli.benchmark import blas_kernels
from aced_cli.cli import main
from aced_cli.training import runtime
from aced_cli.training.runtime import get_blas_threads

pytestmark = pytest.mark.skipif(
    platform.machine().lower() not in ("x86_64", "amd64") or get_blas_threads() is None,
    reason="OPENBLAS_CORETYPE names x86-64 kernels of OpenBLAS",
)


def test_each_kernel_runs_in_its_own_process_and_the_same_kernels_share_a_figure(monkeypatch):
    # Nehalem (SSE4.2) runs on any x86-64 CPU of the last 15 years, and is nobody's pick for AVX hardware;
    # "Nehalem" twice: two names, one kernel set
    monkeypatch.setattr(blas_kernels, "CANDIDATES", ("Nehalem", "nehalem"))
    found = blas_kernels.compare("Pendulum-v1", threads=1, rounds=1, repeats=2)
    rows = {row["kernels"]: row for row in found["kernels"]}
    assert list(rows) == [blas_kernels.DEFAULT, "Nehalem", "nehalem"]
    assert rows["Nehalem"]["ran"] == rows["nehalem"]["ran"] == "Nehalem"
    assert rows["Nehalem"]["seconds"] == rows["nehalem"]["seconds"] > 0  # the best of both names' runs
    pick = rows[blas_kernels.DEFAULT]
    assert pick["ran"] == found["pick"] and pick["vs_pick"] == 1.0
    assert rows["Nehalem"]["vs_pick"] == pytest.approx(rows["Nehalem"]["seconds"] / pick["seconds"])
    if found["pick"] == "Nehalem":  # an old CPU: the pick is the only kernel set timed
        assert found["use"] is None
    else:
        assert found["use"] in (None, "Nehalem")
        assert (found["use"] == "Nehalem") == (rows["Nehalem"]["vs_pick"] < blas_kernels.AS_FAST)


@pytest.mark.long
def test_a_kernel_the_cpu_cannot_run_is_reported_not_raised(monkeypatch, tmp_path, capsys):
    """A real child that dies of SIGILL, as one running AVX-512 kernels on a CPU without them does: here
    a sitecustomize makes the process of the name "SapphireRapids" die so, on any CPU."""
    (tmp_path / "sitecustomize.py").write_text(
        "import os, signal\n"
        "if os.environ.get('OPENBLAS_CORETYPE') == 'SapphireRapids':\n"
        "    os.kill(os.getpid(), signal.SIGILL)\n"
    )
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setattr(blas_kernels, "CANDIDATES", ("SapphireRapids", "Nehalem"))
    assert main(["bench", "--blas-kernels", "--env", "Pendulum-v1", "--threads", "1", "--json"]) == 0
    found = json.loads(capsys.readouterr().out)
    rows = {row["kernels"]: row for row in found["kernels"]}
    assert rows["SapphireRapids"] == {
        "kernels": "SapphireRapids",
        "error": "stopped by SIGILL (an instruction this CPU lacks)",
    }
    assert rows["Nehalem"]["ran"] == "Nehalem" and rows["Nehalem"]["seconds"] > 0
    assert found["advice"].startswith(("OpenBLAS's own pick", "Nehalem takes"))
    console = Console(width=200, record=True)
    console.print(blas_kernels.table(found))  # what the command prints without --json
    out = " ".join(console.export_text().split())
    assert re.search(r"SapphireRapids . stopped by SIGILL \(an instruction this CPU lacks\) . - . -", out)


def test_the_advice_names_the_fastest_other_kernels_or_none():
    def found(pick_s, other_s):
        return {
            "pick": "Haswell",
            "use": "SkylakeX" if other_s / pick_s < blas_kernels.AS_FAST else None,
            "kernels": [
                {"kernels": blas_kernels.DEFAULT, "ran": "Haswell", "seconds": pick_s, "vs_pick": 1.0},
                {"kernels": "SkylakeX", "ran": "SkylakeX", "seconds": other_s, "vs_pick": other_s / pick_s},
            ],
        }

    assert blas_kernels.advice(found(1.0, 0.72)) == (
        "SkylakeX takes 0.72x the time of OpenBLAS's pick (Haswell): run OPENBLAS_CORETYPE=SkylakeX "
        "aced train ... (or aced sweep ...) on this machine."
    )
    assert blas_kernels.advice(found(1.0, 0.99)) == (
        "OpenBLAS's own pick (Haswell) is as fast as any here: leave OPENBLAS_CORETYPE unset."
    )


def test_the_options_of_the_other_measurements_change_nothing_and_are_said_to(monkeypatch, capsys):
    monkeypatch.setattr(blas_kernels, "CANDIDATES", ())  # OpenBLAS's pick alone: the options are the point
    args = ["bench", "--blas-kernels", "--env", "Pendulum-v1", "--threads", "1", "--json"]
    assert main([*args, "--steps", "500", "--updates", "5", "--no-memory"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["kernels"][0]["kernels"] == blas_kernels.DEFAULT
    assert out.err.splitlines() == [
        f"aced: warning: {flag} changes nothing with --blas-kernels, which times the update's matmuls alone (ignored)"
        for flag in ("--steps", "--updates", "--no-memory")
    ]


LACKED = [k for k in runtime.KERNEL_NEEDS if k not in runtime.kernels_this_cpu_runs(runtime.cpu_flags() or set())]


@pytest.mark.long
@pytest.mark.skipif(runtime.cpu_flags() is None or not LACKED, reason="needs a kernel set this CPU lacks")
def test_the_kernel_sets_this_cpu_runs_are_said(monkeypatch, capsys):
    """A set whose instructions the CPU lacks (AVX-512 on an AVX2 CPU) is named without its child dying,
    and one sentence says which sets run here."""
    monkeypatch.setattr(blas_kernels, "CANDIDATES", ("Nehalem", LACKED[-1]))
    assert main(["bench", "--blas-kernels", "--env", "Pendulum-v1", "--threads", "1", "--json"]) == 0
    found = json.loads(capsys.readouterr().out)
    rows = {row["kernels"]: row for row in found["kernels"]}
    lacks = " and ".join(
        runtime._INSTRUCTIONS[f] for f in runtime.KERNEL_NEEDS[LACKED[-1]] if f not in runtime.cpu_flags()
    )
    assert rows[LACKED[-1]] == {"kernels": LACKED[-1], "error": f"needs {lacks}, which this CPU lacks (SIGILL)"}
    assert found["this_cpu"] == f"This CPU runs the kernel sets Nehalem, not {LACKED[-1]}."


def test_the_sentence_of_the_sets_this_cpu_runs():
    def found(*rows):
        return {"kernels": [{"kernels": blas_kernels.DEFAULT, "ran": "Haswell", "seconds": 1.0}, *rows]}

    ok = {"kernels": "Zen", "ran": "Haswell", "seconds": 1.0}
    assert blas_kernels.runs_here(found(ok)) == "This CPU runs every kernel set timed (Zen)."
    bad = [{"kernels": k, "error": "stopped by SIGILL (an instruction this CPU lacks)"} for k in ("SkylakeX", "X")]
    assert blas_kernels.runs_here(found(ok, *bad)) == "This CPU runs the kernel sets Zen, not SkylakeX, X."
