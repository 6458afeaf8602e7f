"""Damaged run folders through aced info, report, plot and a resume: one sentence naming the file (exit 2),
or a warning saying what was skipped while the command goes on; never a traceback."""

import json
import random
import shutil
from pathlib import Path

import pytest
from helpers import SAC, write_run

import aced_cli
from aced_cli.cli import main
from aced_cli.results.info import run_facts
from aced_cli.training.folder import read_progress

RESULTS = Path(__file__).resolve().parents[1] / "results"
REAL_RUN = RESULTS / "table3" / "Hopper-v4" / "sac" / "s0"  # a committed run: config.json and progress.csv
HEADER = "step,time,eval_return_mean,eval_return_std"


@pytest.fixture(autouse=True)
def wide_terminal(monkeypatch):
    monkeypatch.setenv("COLUMNS", "300")  # rich wraps no cell: a message is found whole


def run_with(tmp_path, progress: bytes, name="run", **settings) -> Path:
    """A run folder whose progress.csv holds exactly these bytes."""
    path = write_run(tmp_path / name, [], steps=200_000, **({"env": "Pendulum-v1"} | settings))
    (path / "progress.csv").write_bytes(progress)
    return path


def cli(capsys, *args) -> tuple[int, str, list[str]]:
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err.splitlines()


def assert_only_aced_lines(err: list[str]) -> None:
    assert all(line.startswith("aced: ") for line in err), err


def one_error(err: list[str], *words) -> str:
    """The one line of an exit-2 error, which names ``words`` (the file, the line, the setting)."""
    assert len(err) == 1 and err[0].startswith("aced: error: "), err
    for w in words:
        assert str(w) in err[0], (w, err[0])
    return err[0]


def warning_about(err: list[str], *words) -> str:
    found = [line for line in err if line.startswith("aced: warning: ") and all(str(w) in line for w in words)]
    assert len(found) == 1, err
    return found[0]


# ---------------------------------------------------------------------------
# progress.csv


def test_a_last_line_cut_mid_number_is_skipped_not_read_as_an_evaluation(tmp_path, capsys):
    """The write of the last row stopped at "-13" of -1,367.6...: not a best of -13.0."""
    rows = "5000,1.0,-1500.2,3.0\r\n10000,2.0,-1367.6,3.0\r\n15000,3.0,-1402.9,3.0\r\n"
    run = run_with(tmp_path, f"{HEADER}\r\n{rows}15000,3.5,-13".encode())
    code, out, err = cli(capsys, "info", run)
    assert code == 0 and "-1,367.6 at step 10,000" in out and "-13.0" not in out
    warning_about(err, run / "progress.csv", "line 5", "did not finish")
    code, out, err = cli(capsys, "report", run, "--json")
    assert code == 0 and json.loads(out)["runs"][0]["best"] == pytest.approx(-1367.6)
    warning_about(err, run / "progress.csv", "line 5")


@pytest.mark.parametrize(
    "row, why",
    [
        (b"10000,2.0,abc,3.0", "eval_return_mean 'abc' is not a number"),
        (b"10000,2.0,,3.0", "no eval_return_mean"),
        (b",2.0,-5.0,3.0", "no step"),
        (b"10000,2.0,-5.0,3.0,7,8", "6 fields where the header has 4"),
        (b"10000,2.0", "2 fields where the header has 4"),
        (b"10000,2.0,-5.0\xff\xfe,3.0", "not UTF-8 text"),
        (b"10000.5,2.0,-5.0,3.0", "not a whole number"),
        (b"10000,2.0,nan,3.0", "eval_return_mean is nan"),
    ],
)
def test_an_unreadable_row_is_skipped_with_its_line_and_the_rest_read(row, why, tmp_path, capsys):
    run = run_with(tmp_path, f"{HEADER}\r\n5000,1.0,-40.0,1.0\r\n".encode() + row + b"\r\n15000,3.0,-30.0,1.0\r\n")
    for command in (["info", run], ["report", run, "--json"], ["plot", run]):
        code, out, err = cli(capsys, *command)
        assert code == 0
        assert_only_aced_lines(err)
        warning_about(err, run / "progress.csv", "skipped 1 row", "line 3", why)
    code, out, _ = cli(capsys, "report", run, "--json")
    assert [r["best"] for r in json.loads(out)["runs"]] == [-30.0] and json.loads(out)["runs"][0]["steps"] == 15000


def test_many_skipped_rows_make_one_warning_with_their_lines(tmp_path, capsys):
    rows = "".join(f"{5000 * i},1.0,{'x' if i in (2, 3, 4, 7) else -i},1.0\r\n" for i in range(1, 9))
    run = run_with(tmp_path, f"{HEADER}\r\n{rows}".encode())
    code, out, err = cli(capsys, "info", run)
    assert code == 0 and len(err) == 1
    warning_about(err, "skipped 4 rows", "lines 3-5, 8", "and 1 more")
    assert read_progress(run / "progress.csv")[0][-1]["step"] == 40000


@pytest.mark.parametrize(
    "content, words",
    [
        (b"st\xffep,time\r\n5000,1.0\r\n", ["line 1", "not UTF-8"]),
        (b"time,eval_return_mean\r\n1.0,5.0\r\n", ["line 1", "no 'step' column"]),
        (b"step,step,eval_return_mean\r\n5000,5000,1.0\r\n", ["line 1", "'step' twice"]),
    ],
)
def test_an_unreadable_header_is_one_sentence_naming_the_file(content, words, tmp_path, capsys):
    run = run_with(tmp_path, content)
    for command in ("info", "report", "plot"):
        code, _, err = cli(capsys, command, run)
        assert code == 2
        one_error(err, run / "progress.csv", *words)


@pytest.mark.parametrize("name", ["progress.csv", "config.json"])
def test_a_folder_where_a_file_should_be_is_one_sentence(name, tmp_path, capsys):
    run = run_with(tmp_path, f"{HEADER}\r\n5000,1.0,-40.0,1.0\r\n".encode())
    (run / name).unlink()
    (run / name).mkdir()
    for command in ("info", "report", "plot"):
        code, _, err = cli(capsys, command, run)
        assert code == 2
        one_error(err, run / name, "is a folder, not a file")


def test_a_checkpoint_that_is_a_folder_is_not_offered_for_a_resume(tmp_path, capsys):
    run = run_with(tmp_path, f"{HEADER}\r\n5000,1.0,-40.0,1.0\r\n".encode())
    (run / "checkpoint.npz").mkdir()
    (run / "buffer.npz").write_bytes(b"PK\x03\x04 not a zip")
    code, out, err = cli(capsys, "info", run)
    assert code == 0 and err == []
    assert "not a readable checkpoint" in out and "aced train --resume" not in out


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory) -> Path:
    """A finished run with its checkpoint.npz and buffer.npz, evaluated at its last step."""
    run = tmp_path_factory.mktemp("saved") / "run"
    aced_cli.train(
        env="Pendulum-v1", steps=60, learning_starts=30, eval_every=30, eval_episodes=1, hidden=(8, 8),
        batch_size=16, quiet=True, out=run,
    )  # fmt: skip
    return run


@pytest.mark.parametrize(
    "name, damage, why",
    [
        ("checkpoint.npz", "cut", "{run}/checkpoint.npz is not a readable checkpoint"),
        ("buffer.npz", "cut", "{run}/buffer.npz is not a readable replay buffer of the checkpoint's step 60"),
        ("buffer.npz", "remove", "{run}/checkpoint.npz has no buffer.npz beside it (the replay buffer saved with it)"),
    ],
)
@pytest.mark.parametrize("finished", [True, False])
def test_a_damaged_checkpoint_or_buffer_is_named_not_reported_absent_or_resumable(
    name, damage, why, finished, saved_run, tmp_path, capsys
):
    """A truncated checkpoint.npz read as "no checkpoint.npz here"; a truncated buffer.npz as resumable."""
    run = tmp_path / "run"
    shutil.copytree(saved_run, run)
    if damage == "cut":
        (run / name).write_bytes((run / name).read_bytes()[:2000])
    else:
        (run / name).unlink()
    if not finished:
        data = json.loads((run / "config.json").read_text())
        data["config"]["steps"] = 1000
        write_config(run, data)
    code, out, err = cli(capsys, "info", run)
    assert code == 0 and err == []
    resume = dict(run_facts(run))["resume"]
    assert resume == ("finished; it cannot train longer: " if finished else "no: ") + why.format(run=run)
    assert "--resume" not in resume and "no checkpoint.npz and buffer.npz" not in resume


def test_truncated_at_every_offset_a_real_progress_csv_reads_a_prefix_of_its_rows(tmp_path, capsys):
    """A crash may stop a write anywhere: what is read is always rows that were written (the last
    one whole but for its last cell), never a number cut short."""
    if not REAL_RUN.is_dir():
        pytest.skip("no results/table3 in this checkout")
    full = b"".join((REAL_RUN / "progress.csv").read_bytes().splitlines(keepends=True)[:6])
    truth = read_progress(REAL_RUN / "progress.csv")[0][:5]
    run = tmp_path / "run"
    shutil.copytree(REAL_RUN, run)
    for cut in range(len(full) + 1):
        (run / "progress.csv").write_bytes(full[:cut])
        try:
            rows, _ = read_progress(run / "progress.csv")
        except Exception as exc:  # only a header cut mid-name and closed by a line ending could raise
            pytest.fail(f"offset {cut}: {exc}")
        assert rows == truth[: len(rows)] or (
            rows[:-1] == truth[: len(rows) - 1]
            and list(rows[-1].values())[:-1] == list(truth[len(rows) - 1].values())[:-1]
        ), cut
        if cut % 131 == 0:  # and through the commands, on a sample of the offsets
            for command in ("info", "report"):
                code, _, err = cli(capsys, command, run)
                assert code == 0, (cut, err)
                assert_only_aced_lines(err)


def test_random_damage_never_raises_through_the_commands(tmp_path, capsys):
    """Seeded random byte edits of a real progress.csv: exit 0 or 2, and only aced's lines on stderr."""
    if not REAL_RUN.is_dir():
        pytest.skip("no results/table3 in this checkout")
    clean = b"".join((REAL_RUN / "progress.csv").read_bytes().splitlines(keepends=True)[:10])
    run = tmp_path / "run"
    shutil.copytree(REAL_RUN, run)
    rng = random.Random(21)
    for trial in range(12):
        data = bytearray(clean)
        for _ in range(rng.randint(1, 5)):
            i = rng.randrange(len(data))
            edit = rng.choice([bytes([rng.randrange(256)]), b",", b"\n", b'"', b"\x00", b"\xff", b"1e308", b"-"])
            data[i : i + rng.randint(0, 3)] = edit
        (run / "progress.csv").write_bytes(bytes(data))
        for command in ("info", "report", "plot"):
            code, _, err = cli(capsys, command, run)
            assert code in (0, 2), (trial, bytes(data), err)
            assert_only_aced_lines(err)
            if code == 2:  # one sentence, after the warnings of what was skipped
                assert sum(line.startswith("aced: error: ") for line in err) == 1, err


def test_returns_beyond_float_range_are_drawn_without_a_traceback(tmp_path, capsys):
    for seed in (0, 1):
        run_with(
            tmp_path,
            f"{HEADER}\r\n100,1.0,1e308,1.0\r\n200,2.0,{'-' * seed}1e308,1.0\r\n".encode(),
            f"s{seed}",
            seed=seed,
        )
    for args in (["plot", tmp_path], ["plot", tmp_path, "--ci"], ["report", tmp_path], ["info", tmp_path / "s0"]):
        code, _, err = cli(capsys, *args)
        assert code == 0 and err == [], (args, err)


@pytest.mark.parametrize(
    "damage, said",
    [
        (lambda lines: lines.__setitem__(2, lines[2].replace(",", ";", 1)), "line 3 did not hold the evaluation"),
        (lambda lines: lines.__setitem__(0, "st\udcffep" + lines[0][4:]), "lines 1-5 did not hold the evaluations"),
        (lambda lines: lines.__delitem__(slice(3, None)), "2 evaluations were missing"),
        (lambda lines: lines.clear(), "progress.csv is missing"),
    ],
    ids=["a-row", "the-header", "cut", "deleted"],
)
def test_a_resume_says_which_lines_of_a_damaged_progress_csv_it_writes_back(damage, said, tmp_path, capsys):
    run = tmp_path / "run"
    aced_cli.train(
        env="Pendulum-v1", steps=400, learning_starts=50, eval_every=100, quiet=True, out=run,
        hidden=(8, 8), batch_size=16, eval_episodes=1,
    )  # fmt: skip
    good = (run / "progress.csv").read_bytes()
    lines = good.decode().split("\n")[:-1]
    assert len(lines) == 5  # the header and 4 evaluations
    damage(lines)
    if lines:
        (run / "progress.csv").write_bytes("".join(f"{line}\n" for line in lines).encode(errors="surrogateescape"))
    else:
        (run / "progress.csv").unlink()
    assert main(["train", "--resume", str(run), "--steps", "450", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"aced: warning: {run / 'progress.csv'}") and said in err, err
    assert "the resume writes the checkpoint's 4 evaluations back" in err
    assert (run / "progress.csv").read_bytes().startswith(good)  # written back whole, before the new session's rows


# ---------------------------------------------------------------------------
# config.json


def write_config(run: Path, data) -> None:
    (run / "config.json").write_text(json.dumps(data))


def good_config(tmp_path) -> tuple[Path, dict]:
    run = write_run(tmp_path / "run", [(5000, -40.0)], steps=200_000, env="Pendulum-v1")
    return run, json.loads((run / "config.json").read_text())


@pytest.mark.parametrize(
    "data, words",
    [
        ({"config": None}, ['no "config" object']),
        ({"config": [1, 2]}, ['no "config" object']),
        ([], ['no "config" object', "top level"]),
        ({"spaces": {}}, ['no "config" object']),
    ],
)
def test_a_config_json_without_its_settings_is_one_sentence(data, words, tmp_path, capsys):
    run, _ = good_config(tmp_path)
    write_config(run, data)
    refused_by_every_reader(capsys, run, *words)


def refused_by_every_reader(capsys, run, *words):
    """info, report and plot each refuse the run's config.json in one sentence with ``words``."""
    for command in ("info", "report", "plot"):
        code, _, err = cli(capsys, command, run)
        assert code == 2
        one_error(err, run / "config.json", *words)


@pytest.mark.parametrize(
    "key, value, words",
    [
        ("steps", "abc", ['"steps" is "abc"', "whole number"]),
        ("hidden", 5, ['"hidden" is 5', "list of whole numbers"]),
        ("alpha", 3, ['"alpha" is 3', "a string"]),
        ("joint", 1, ['"joint" is 1', "true or false"]),
        ("seed", True, ['"seed" is true']),
        ("lr", "3e-4", ['"lr" is "3e-4"', "a number"]),
        ("n", None, ['"n_samples" is null']),  # the old name of the sample count, as results/table3 has it
        ("policy", "xyz", ["settings no run can have", "unknown policy 'xyz'"]),
        ("n_samples", 1, ["settings no run can have", "--n must be at least 2"]),
        ("gamma", 1.5, ["settings no run can have", "--gamma"]),
        ("alpha", "-1", ["settings no run can have", "--alpha"]),
        ("steps", 0, ["--steps must be at least 1"]),
        ("policy_delay", 10**20, ["settings no run can have", "--policy-delay must be at most"]),
        ("target_noise_clip", 1e308, ["settings no run can have", "--target-noise-clip must be at most 1,000"]),
    ],
)
def test_settings_of_the_wrong_type_or_that_no_run_can_have_are_refused(key, value, words, tmp_path, capsys):
    run, data = good_config(tmp_path)
    data["config"][key] = value
    write_config(run, data)
    refused_by_every_reader(capsys, run, *words)


@pytest.mark.parametrize(
    "raw, words", [(b'{"config": {', ["not valid JSON", "line 1"]), (b"\xff\xfe{}", ["not UTF-8"])]
)
def test_a_config_json_that_is_not_json_is_one_sentence(raw, words, tmp_path, capsys):
    run, _ = good_config(tmp_path)
    (run / "config.json").write_bytes(raw)
    code, _, err = cli(capsys, "report", run)
    assert code == 2
    one_error(err, run / "config.json", *words)


def test_every_setting_of_a_real_config_json_replaced_by_null_list_or_string(tmp_path, capsys):
    """null and [] are never a setting's value; a string is one only where the setting is a string."""
    if not REAL_RUN.is_dir():
        pytest.skip("no results/table3 in this checkout")
    run = tmp_path / "run"
    shutil.copytree(REAL_RUN, run)
    real = json.loads((REAL_RUN / "config.json").read_text())
    for key, old in real["config"].items():
        for value in (None, [], "abc"):
            data = json.loads(json.dumps(real))
            data["config"][key] = value
            write_config(run, data)
            code, _, err = cli(capsys, "info", run)
            if value is None or value == [] or not isinstance(old, str):
                assert code == 2, (key, value)
            assert_only_aced_lines(err)
            if code == 2:
                one_error(err, run / "config.json")


def test_the_committed_runs_read_with_no_word_but_the_one_copied_seed(capsys):
    """results/diagnostics repeats results/table3's SAC seed 0 to 100k: counted once, from table3's."""
    if not (RESULTS / "diagnostics").is_dir():
        pytest.skip("no results/ in this checkout")
    code, out, err = cli(capsys, "report", RESULTS, "--json")
    assert code == 0 and len(err) == 1
    warning_about(err, "Hopper-v4 sac seed 0 is in 2 folders", f"counted once, from {RESULTS / 'table3'}")
    sac = next(g for g in json.loads(out)["groups"] if g["env"] == "Hopper-v4" and g["variant"] == "sac")
    assert sac["seeds"] == [0, 1, 2, 3]


# ---------------------------------------------------------------------------
# one seed in two folders


def test_a_seed_in_two_folders_counts_once_from_the_one_that_got_furthest(tmp_path, capsys):
    write_run(tmp_path / "a" / "s0", [(100, 10.0), (200, 20.0)], steps=300, env="Hopper-v4", seed=0)
    write_run(tmp_path / "b" / "s0", [(100, 10.0), (200, 20.0), (300, 90.0)], env="Hopper-v4", seed=0)
    write_run(tmp_path / "a" / "s1", [(100, 30.0)], steps=100, env="Hopper-v4", seed=1)
    write_run(tmp_path / "a" / "sac", [(100, 30.0)], steps=100, env="Hopper-v4", seed=0, **SAC)
    code, out, err = cli(capsys, "report", tmp_path / "a", tmp_path / "b", "--horizon", "300", "--json")
    assert code == 0
    cell = next(g for g in json.loads(out)["groups"] if g["variant"] == "dm-power-0.25")
    assert cell["seeds"] == [0, 1] and cell["best"]["mean"] == pytest.approx((90 + 30) / 2)
    line = warning_about(err, "seed 0", tmp_path / "a" / "s0", tmp_path / "b" / "s0")
    assert f"counted once, from {tmp_path / 'b' / 's0'}" in line and "furthest" in line
    assert len(err) == 1  # once, not once per cell or per command step


def test_of_two_copies_as_far_the_first_in_path_order_counts(tmp_path, capsys):
    for copy, best in (("a", 10.0), ("b", 50.0)):
        write_run(tmp_path / copy / "s0", [(100, 5.0), (200, best)], env="Hopper-v4", seed=0)
    code, out, err = cli(capsys, "report", tmp_path / "b", tmp_path / "a", "--horizon", "200", "--json")
    assert code == 0 and [r["best"] for r in json.loads(out)["runs"]] == [10.0]  # a/ sorts before b/
    warning_about(err, f"counted once, from {tmp_path / 'a' / 's0'}", "first in path order")
    code, out, err = cli(capsys, "plot", tmp_path / "a", tmp_path / "b")
    assert code == 0 and "(1 seed)" in out
    warning_about(err, "seed 0 is in 2 folders")


def test_a_run_reached_through_two_overlapping_paths_is_read_once(tmp_path, capsys):
    write_run(tmp_path / "sweep" / "Hopper-v4" / "s0", [(100, 10.0)], env="Hopper-v4", seed=0)
    again = tmp_path / "sweep" / ".." / "sweep" / "Hopper-v4"  # the same folder, spelled otherwise
    code, out, err = cli(capsys, "report", tmp_path / "sweep", again, "--horizon", "100", "--json")
    assert code == 0 and json.loads(out)["groups"][0]["seeds"] == [0] and len(json.loads(out)["runs"]) == 1
    warning_about(err, "in both", tmp_path / "sweep", again, "read once")
    code, out, err = cli(capsys, "report", tmp_path / "sweep", tmp_path / "sweep", "--horizon", "100", "--json")
    assert code == 0 and len(json.loads(out)["runs"]) == 1
    warning_about(err, "given twice")


@pytest.mark.parametrize(
    "raw", [b"\xff\xfe", b'{"variants": {"x": {"hidden": 5}}}', b'{"variants": {"x": {"foo": 1}}}']
)
def test_a_damaged_sweep_json_names_no_variant_and_the_report_goes_on(raw, tmp_path, capsys):
    write_run(tmp_path / "Hopper-v4" / "sac" / "s0", [(100, 10.0)], env="Hopper-v4", **SAC)
    (tmp_path / "sweep.json").write_bytes(raw)
    for command in ("report", "plot"):
        code, out, err = cli(capsys, command, tmp_path)
        assert code == 0 and "sac" in out
        assert len(err) == 1 and "sweep.json" in err[0] and err[0].startswith("aced: warning: ")


# ---------------------------------------------------------------------------
# A checkpoint whose trainer state is damaged


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("short") / "run"
    tiny = dict(hidden=(8, 8), batch_size=16, eval_episodes=1)
    aced_cli.train(env="Pendulum-v1", steps=80, learning_starts=40, eval_every=40, quiet=True, out=run, **tiny)
    return run


@pytest.mark.parametrize(
    "damage, said",
    [
        (lambda s: s.pop("step"), "'step' is missing"),
        (lambda s: s.update(step="80"), "'step' is \"80\""),
        (lambda s: s.update(step=-1), "'step' is -1"),
        (lambda s: s.update(episodes=2.5), "'episodes' is 2.5"),
        (lambda s: s.update(best_eval="high"), "'best_eval' is \"high\""),
        (lambda s: s.pop("env_rng"), "'env_rng' is missing"),
        (lambda s: s.update(rng={"bit_generator": "Nope"}), "damaged: "),
        (lambda s: s["env_rng"].update(state="x"), "damaged: "),
    ],
    ids=["no-step", "step-text", "step-negative", "episodes-float", "best-text", "no-env-rng", "rng", "env-rng"],
)
def test_a_damaged_trainer_state_is_one_sentence_and_the_folder_is_kept(damage, said, short_run, tmp_path, capsys):
    """These ended in a KeyError or NumPy's own ValueError before."""
    from aced_cli.training.checkpoint import load_npz, save_npz

    run = tmp_path / "run"
    shutil.copytree(short_run, run)
    arrays, meta = load_npz(run / "checkpoint.npz")
    damage(meta["trainer"])
    save_npz(run / "checkpoint.npz", arrays, meta)
    before = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()}
    code, out, err = cli(capsys, "train", "--resume", run, "--steps", 120, "--quiet")
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"aced: error: --resume {run}: the trainer state of its checkpoint.npz is damaged"), err
    assert said in err[0], err
    assert {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()} == before  # nothing lost
