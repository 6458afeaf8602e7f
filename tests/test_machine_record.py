"""The machine a run ran on: config.json records it (and a resume on another one from its step on),
``aced info`` shows it, and ``aced report`` says which machines a cell's hours come from."""

import json
import os
import platform
import re
import subprocess
import sys

import pytest

import aced_cli
from aced_cli.cli import main
from aced_cli.results.info import run_facts
from aced_cli.training.resume import resume
from aced_cli.training.runtime import get_blas_threads, machine

TINY = dict(env="Pendulum-v1", learning_starts=300, eval_every=300, hidden=(16, 16), quiet=True)
X86 = platform.machine().lower() in ("x86_64", "amd64")
OPENBLAS = get_blas_threads() is not None


def machines_of(run):
    return json.loads((run / "config.json").read_text())["machines"]


def aced(*args, kernels: str):
    """``aced ARGS`` in a process of its own whose OpenBLAS runs the kernels named (OPENBLAS_CORETYPE
    is read once, when the library loads)."""
    env = dict(os.environ, OPENBLAS_CORETYPE=kernels)
    code = "import sys; from aced_cli.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_machine_names_the_cpu_as_the_os_does_and_the_cpus_this_process_may_use():
    here = machine()
    if os.path.exists("/proc/cpuinfo"):
        names = re.findall(r"^model name\s*:\s*(.+?)\s*$", open("/proc/cpuinfo").read(), flags=re.M)
        if names:
            assert here["cpu"] == names[0]
    assert here["cpus"] == len(os.sched_getaffinity(0))
    if OPENBLAS:
        assert re.fullmatch(r"OpenBLAS \d+\.\d+\S*", here["blas"])
        assert here["blas_threads"] == get_blas_threads() and here["blas_kernels"]
    else:
        assert here["blas"] is None and here["blas_kernels"] is None


@pytest.mark.skipif(not (X86 and OPENBLAS), reason="OPENBLAS_CORETYPE names x86-64 kernels of OpenBLAS")
def test_a_resume_on_other_kernels_is_recorded_from_its_step_and_reported(tmp_path, capsys):
    """Nehalem (SSE4.2) and Sandybridge (AVX) kernels run on any x86-64 CPU of the last 12 years: two
    "machines" on one host."""
    run = tmp_path / "runs" / "a"
    common = ["--env", "Pendulum-v1", "--learning-starts", "300", "--eval-every", "300", "--hidden", "16,16"]
    aced("train", *common, "--steps", "600", "--out", str(run), "--quiet", kernels="Nehalem")
    first = machines_of(run)
    assert [(m["from_step"], m["blas_kernels"]) for m in first] == [(0, "Nehalem")]
    assert first[0]["cpu"] == machine()["cpu"]
    aced("train", "--resume", str(run), "--steps", "900", "--quiet", kernels="Sandybridge")
    aced("train", "--resume", str(run), "--steps", "1200", "--quiet", kernels="Sandybridge")  # the same machine again
    assert [(m["from_step"], m["blas_kernels"]) for m in machines_of(run)] == [(0, "Nehalem"), (600, "Sandybridge")]
    assert machines_of(run)[0] == first[0]  # what it started on stays as it was

    assert main(["info", str(run)]) == 0
    capsys.readouterr()  # the table wraps at the console's width (COLUMNS=80 under xdist): read its rows instead
    shown = dict(run_facts(run))["machine"]
    assert "from step 0: " in shown and "Nehalem kernels" in shown
    assert "from step 600: " in shown and "Sandybridge kernels" in shown

    aced_cli.train(steps=600, out=tmp_path / "runs" / "b", seed=1, **TINY)  # this process's own kernels
    assert main(["report", str(tmp_path / "runs"), "--markdown"]) == 0
    out = capsys.readouterr().out
    cell = next(line for line in out.splitlines() if line.startswith("| Pendulum-v1"))
    note = next(line for line in out.splitlines() if line.startswith("- hours: from"))
    numbered = dict(re.findall(r"\[(\d)\] ([^;]+?)(?=; \[|\.$)", note))
    assert sorted(numbered) == [str(i) for i in range(1, len(numbered) + 1)]
    nehalem = next(i for i, text in numbered.items() if "Nehalem kernels" in text)
    sandybridge = next(i for i, text in numbered.items() if "Sandybridge kernels" in text)
    assert nehalem != sandybridge and len(numbered) == 2 + (machine()["blas_kernels"] not in ("Nehalem", "Sandybridge"))
    assert re.search(r"\| 0\.\d\d \[[\d,]+\] \|", cell) and set(cell.split("[")[1].split("]")[0].split(",")) == set(
        numbered
    )
    data = json.loads(
        subprocess.run(
            [sys.executable, "-m", "aced_cli", "report", str(tmp_path / "runs"), "--json"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    )
    by_path = {r["path"]: r["machines"] for r in data["runs"]}
    assert [m["blas_kernels"] for m in by_path[str(run)]] == ["Nehalem", "Sandybridge"]


def test_one_machine_is_named_once_and_runs_that_do_not_record_it_are_counted(tmp_path, capsys):
    aced_cli.train(steps=600, out=tmp_path / "runs" / "a", **TINY)
    aced_cli.train(steps=600, out=tmp_path / "runs" / "b", seed=1, **TINY)
    old = tmp_path / "runs" / "b" / "config.json"
    data = json.loads(old.read_text())
    del data["machines"]  # as a version before the record wrote it
    old.write_text(json.dumps(data))
    assert main(["report", str(tmp_path / "runs"), "--markdown"]) == 0
    out = capsys.readouterr().out
    cell = next(line for line in out.splitlines() if line.startswith("| Pendulum-v1"))
    assert "[" not in cell  # one machine: no numbers beside the hours
    here = machine()
    assert f"- hours: on {here['cpu']}, {here['cpus']} CPUs" in out
    assert "; 1 of the 2 runs do not record their machine (made by an earlier version)." in out

    assert main(["info", str(tmp_path / "runs" / "b")]) == 0
    assert "not recorded (config.json of an earlier version)" in capsys.readouterr().out
    resume(tmp_path / "runs" / "b", steps=900, quiet=True)  # from here on, it says
    assert [m["from_step"] for m in machines_of(tmp_path / "runs" / "b")] == [600]


@pytest.mark.parametrize("record", ["a word", [1, "x"], [{"from_step": "zero", "cpu": "x"}], {"cpu": "x"}])
def test_a_damaged_machine_record_is_read_as_none(record, tmp_path, capsys):
    """A record that is not a list of machines with their steps changes no figure and raises nothing."""
    run = tmp_path / "a"
    aced_cli.train(steps=600, out=run, **TINY)
    data = json.loads((run / "config.json").read_text())
    data["machines"] = record
    (run / "config.json").write_text(json.dumps(data))
    assert main(["report", str(run), "--markdown"]) == 0
    out = capsys.readouterr().out
    assert "- hours:" not in out and "| Pendulum-v1 | dm-power-0.25 | 1 (0) |" in out
    assert main(["info", str(run)]) == 0
    assert "not recorded" in capsys.readouterr().out
    resume(run, steps=900, quiet=True)  # a resume puts a record of its own in its place
    assert [m["from_step"] for m in machines_of(run)] == [600]
