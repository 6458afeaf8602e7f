"""aced collect: the two small files of each finished run, into a results tree at the same path; what is
there and finished is never overwritten; and back, a results tree into a new sweep folder that aced sweep
then counts as finished."""

import json
import os
from pathlib import Path

import pytest

import aced_cli
from aced_cli.cli import main

TESTS = Path(__file__).parent
TINY = dict(env="Pendulum-v1", learning_starts=300, eval_every=300, hidden=(16, 16), quiet=True)
SWEEP_TINY = (
    "--steps 600 --learning-starts 200 --eval-every 200 --eval-episodes "
    "1 --hidden 16,16 --batch-size 32 --buffer-size 5000"
).split()


@pytest.fixture
def sweep(tmp_path):
    """A folder laid out as a sweep's: two finished runs with checkpoints and buffers, one stopped at
    300 of its 600 steps (as a resume with --steps 600 would find it)."""
    root = tmp_path / "sweep"
    for seed in (0, 1):
        aced_cli.train(steps=600, seed=seed, out=root / "Pendulum-v1" / "dm-power-0.25" / f"s{seed}", **TINY)
    stopped = root / "Pendulum-v1" / "dm-power-0.25" / "s2"
    aced_cli.train(steps=300, seed=2, out=stopped, **TINY)
    data = json.loads((stopped / "config.json").read_text())
    data["config"]["steps"] = 600
    (stopped / "config.json").write_text(json.dumps(data))
    return root


def files_under(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_the_finished_runs_small_files_are_copied_at_their_path_and_read_the_same(sweep, tmp_path, capsys):
    into = tmp_path / "results"
    assert main(["collect", str(sweep), str(into)]) == 0
    out = capsys.readouterr().out
    runs = [f"Pendulum-v1/dm-power-0.25/s{seed}" for seed in (0, 1)]
    assert files_under(into) == {
        f"{run}/{name}": (sweep / run / name).read_bytes() for run in runs for name in ("config.json", "progress.csv")
    }
    assert all(f"copied {run} -> {into / run}" in out for run in runs)
    assert "aced collect: 2 copied; 0 already there; 1 not finished, not copied" in out
    assert "dm-power-0.25/s2 at 300 of 600" in out
    # what aced report reads from the copies is what it reads from the finished runs of the sweep
    assert main(["report", str(into), "--json"]) == 0
    copied = json.loads(capsys.readouterr().out)
    assert main(["report", *(str(sweep / run) for run in runs), "--json"]) == 0
    original = json.loads(capsys.readouterr().out)
    assert copied["groups"] == original["groups"]

    before = files_under(into)
    assert main(["collect", str(sweep), str(into)]) == 0
    assert "aced collect: 0 copied; 2 already there; 1 not finished" in capsys.readouterr().out
    assert files_under(into) == before


def test_a_finished_run_there_is_never_overwritten_and_an_unfinished_copy_is_replaced(sweep, tmp_path, capsys):
    into = tmp_path / "results"
    assert main(["collect", str(sweep), str(into)]) == 0
    capsys.readouterr()
    other = into / "Pendulum-v1" / "dm-power-0.25" / "s0" / "progress.csv"
    edited = other.read_bytes().replace(b"\n600,", b"\n600,9", 1)  # another finished run's last row
    assert edited != other.read_bytes()
    other.write_bytes(edited)
    partial = into / "Pendulum-v1" / "dm-power-0.25" / "s1" / "progress.csv"
    lines = partial.read_bytes().splitlines(keepends=True)
    partial.write_bytes(b"".join(lines[:-1]))  # copied by hand before the run's last evaluation
    assert main(["collect", str(sweep), str(into)]) == 0
    captured = capsys.readouterr()
    assert other.read_bytes() == edited
    assert "holds another finished run than" in captured.err and str(other.parent) in captured.err
    assert partial.read_bytes() == (sweep / "Pendulum-v1" / "dm-power-0.25" / "s1" / "progress.csv").read_bytes()
    assert "(over an unfinished copy)" in captured.out
    assert "1 copied; 0 already there; 1 left as they were (see the warnings)" in captured.out


def test_a_run_resumed_to_more_steps_replaces_its_shorter_copy_and_no_other_run_does(sweep, tmp_path, capsys):
    into = tmp_path / "results"
    assert main(["collect", str(sweep), str(into)]) == 0
    capsys.readouterr()
    runs = sweep / "Pendulum-v1" / "dm-power-0.25"
    aced_cli.resume(runs / "s0", steps=900, quiet=True)  # as issue 32's runs went: to 100k, then 200k
    aced_cli.resume(runs / "s1", steps=900, quiet=True)
    copies = into / "Pendulum-v1" / "dm-power-0.25"
    # s1's copy is another run of 600 steps: an earlier row differs, so the sweep's run does not extend it
    lines = (copies / "s1" / "progress.csv").read_bytes().splitlines(keepends=True)
    lines[1] = lines[1].replace(b",", b",9", 1)
    (copies / "s1" / "progress.csv").write_bytes(b"".join(lines))
    other = files_under(copies / "s1")
    assert main(["collect", str(sweep), str(into)]) == 0
    captured = capsys.readouterr()
    assert files_under(copies / "s0") == {
        name: (runs / "s0" / name).read_bytes() for name in ("config.json", "progress.csv")
    }
    assert "copied Pendulum-v1/dm-power-0.25/s0 -> " in captured.out
    assert "(the same run, extended from 600 to 900 steps)" in captured.out
    assert "1 copied; 0 already there; 1 left as they were" in captured.out
    assert files_under(copies / "s1") == other and "holds another finished run than" in captured.err
    assert main(["report", str(copies / "s0"), "--json"]) == 0
    (read,) = json.loads(capsys.readouterr().out)["runs"]
    assert (read["total_steps"], read["evaluated_to"], read["finished"]) == (900, 900, True)


def test_a_dry_run_copies_nothing(sweep, tmp_path, capsys):
    assert main(["collect", str(sweep), str(tmp_path / "results"), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "would copy Pendulum-v1/dm-power-0.25/s0" in out and "aced collect: 2 to copy" in out
    assert not (tmp_path / "results").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["{tmp}/nowhere", "{out}"], "nowhere: no such folder"),
        (["{tmp}", "{out}"], "no run folders (with a config.json) in"),
        (["{sweep}", "{sweep}/results"], "is inside"),
        (["{sweep}", "{file}"], "is a file, not a folder to copy runs into"),
        # a destination that holds the source: the copies would sit beside the runs, each read twice
        (["{sweep}/Pendulum-v1", "{sweep}"], "sweep holds {sweep}/Pendulum-v1: the copies would sit beside"),
        (["{sweep}", "{root}"], "holds {sweep}: the copies would sit beside the runs, and aced report would read"),
        (["{sweep}/Pendulum-v1/dm-power-0.25/s0", "{sweep}/Pendulum-v1"], "copy them to a folder outside it"),
    ],
)
def test_bad_collect_input_is_one_sentence(args, message, sweep, tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    (tmp_path / "file").write_text("x")
    fill = dict(tmp=empty, out=tmp_path / "results", sweep=sweep, file=tmp_path / "file", root=tmp_path)
    before = files_under(tmp_path)
    assert main(["collect", *(a.format(**fill) for a in args)]) == 2
    err = capsys.readouterr().err
    assert message.format(**fill) in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert files_under(tmp_path) == before  # nothing copied


def test_a_results_tree_fills_a_new_sweep_folder_that_the_sweep_counts_as_finished(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("ACED_NUMBA", "0")  # the sweep's runs are processes of their own
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]))
    first, results, second = tmp_path / "first", tmp_path / "results", tmp_path / "second"
    sweep = ["sweep", "--envs", "Pendulum-v1", "--variants", "sac", "--seeds", "1", "--quiet", *SWEEP_TINY]
    assert main([*sweep, "--out", str(first)]) == 0
    assert main(["collect", str(first), str(results)]) == 0
    assert main(["collect", str(results), str(second)]) == 0  # on a new machine: the committed runs in
    capsys.readouterr()
    assert main([*sweep, "--out", str(second)]) == 0
    out = capsys.readouterr().out
    assert "Pendulum-v1/sac/s0" in out and "skipped" in out and "600/600" in out
    assert sorted(p.name for p in (second / "Pendulum-v1" / "sac" / "s0").iterdir()) == [
        "config.json",
        "progress.csv",
    ]  # nothing ran: no checkpoint, no buffer
