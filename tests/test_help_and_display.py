"""What a newcomer sees: help texts whole, a progress bar whose ETA is that of learning and that
starts at a resumed run's step, tables not cut in a pipe, a README whose commands say what they do,
and examples that write where git does not look."""

import importlib.util
import inspect
import io
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from rich.console import Console
from typer.main import get_command

import aced_cli
from aced_cli.cli import app, main
from aced_cli.runs.variants import parse_train_flags
from aced_cli.training import display
from aced_cli.training.resume import resume

REPO = Path(__file__).resolve().parents[1]
TINY = dict(hidden=(16, 16), batch_size=32, eval_episodes=1)

# ---------------------------------------------------------------------------
# --help


MARKUP = re.compile(r"\[[a-z][^\[\]]*\]")  # what Rich reads as a markup tag: [video], [bold]


def _flat(text: str) -> str:
    return " ".join(re.sub("[│╭╮╰╯─]", " ", text).split())


def test_every_help_text_keeps_its_bracketed_words(capsys):
    """Rich reads '[video]' as markup and drops it ('needs aced-cli'): every one written in a help
    text (escaped as '\\[video]') must be in the rendered --help."""
    seen = []
    for name, command in get_command(app).commands.items():
        texts = [command.help or ""] + [getattr(p, "help", None) or "" for p in command.params]
        assert main([name, "--help"]) == 0
        shown = _flat(capsys.readouterr().out)
        for text in texts:
            for tag in MARKUP.findall(text.replace("\\[", "[")):
                assert tag in shown, f"aced {name} --help lost {tag}"
                seen.append(tag)
    assert {"[video]", "[ray]", "[fast]", "[plot]"} <= set(seen)


# ---------------------------------------------------------------------------
# The progress bar


class FakeTime:
    now = 0.0

    @classmethod
    def perf_counter(cls) -> float:
        return cls.now


@pytest.fixture
def fake_time(monkeypatch):
    """The Reporter's clock, moved by hand (Rich's own refresh keeps its real one)."""
    FakeTime.now = 0.0
    monkeypatch.setattr(display, "time", FakeTime)


def _shown(reporter) -> str:
    out = Console(file=io.StringIO(), width=300)
    out.print(reporter.progress.get_renderable())
    return out.file.getvalue()


def _warm_up_then_learn(reporter, total_warm_up=10_000, until=12_000, names=("alpha", "regularizer")):
    """1000 steps/s of random warm-up, then 100 steps/s of learning (the trainer reports alpha once it updates;
    TD3 shows no values, ``names=()``)."""
    for step in range(100, until + 1, 100):
        learning = step > total_warm_up
        FakeTime.now = step / 1000 if not learning else total_warm_up / 1000 + (step - total_warm_up) / 100
        shown = {name: (0.5 if learning else None) for name in names}
        reporter.update(step, step / FakeTime.now, None, None, shown, learning)
        if step == total_warm_up:
            yield "warm-up"
    yield "learning"


@pytest.mark.parametrize("names", [("alpha", "regularizer"), ()], ids=["aced", "td3"])
def test_the_bar_says_warm_up_then_the_eta_of_learning(names, fake_time):
    reporter = display.Reporter(Console(file=io.StringIO(), force_terminal=True, width=300), total=200_000)
    phases = _warm_up_then_learn(reporter, names=names)
    next(phases)
    assert "ETA warm-up" in _shown(reporter)  # not 0:03:10 at the warm-up's 1000 steps/s
    next(phases)
    # learning since step 10,100 (t = 11 s) at 100 steps/s: 188,000 steps left are 1,880 s
    shown = _shown(reporter)
    assert "ETA 0:31:20" in shown and "100 steps/s" in shown
    reporter.close()


def test_the_plain_lines_say_the_same(fake_time):
    out = io.StringIO()
    reporter = display.Reporter(Console(file=out, width=300), total=200_000, plain_every_s=0.0)
    list(_warm_up_then_learn(reporter))
    lines = out.getvalue().splitlines()
    assert "ETA warm-up" in lines[99]  # step 10,000
    assert "step    12000/200000     100 steps/s  ETA 0:31:20" in lines[-1]


def test_a_resumed_bar_starts_at_the_resumed_step(fake_time):
    out = io.StringIO()
    reporter = display.Reporter(Console(file=out, force_terminal=True, width=300), total=200_000, start=100_000)
    assert "100,000/200,000" in _shown(reporter)
    reporter.close()
    # without ``start`` there is no bar until the first report, which brings its step
    out = io.StringIO()
    reporter = display.Reporter(Console(file=out, force_terminal=True, width=300), total=200_000)
    assert reporter.progress is None
    reporter.update(100_100, 90.0, None, None, {"alpha": 0.5, "regularizer": -0.3}, True)
    assert "100,100/200,000" in _shown(reporter)
    reporter.close()
    assert not re.search(r"(?<![\d,])0/200,000", out.getvalue())


def test_a_resumed_run_never_shows_step_0(tmp_path):
    run_dir = tmp_path / "run"
    aced_cli.train(env="Pendulum-v1", steps=300, learning_starts=200, eval_every=0, quiet=True, out=run_dir, **TINY)
    out = io.StringIO()
    resume(run_dir, steps=400, console=Console(file=out, force_terminal=True, width=300))
    shown = out.getvalue()
    assert "400/400" in shown and not re.search(r"(?<![\d,])0/400", shown)


# ---------------------------------------------------------------------------
# Tables in a pipe


def test_tables_written_to_a_pipe_are_not_cut(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("COLUMNS", raising=False)  # a pipe that says no width (pytest-xdist's workers say 80)
    run_dir = tmp_path / "a-run-folder-whose-name-alone-is-wider-than-the-eighty-columns-of-a-console"
    args = ["train", "--env", "Pendulum-v1", "--steps", "300", "--learning-starts", "200", "--eval-every", "300"]
    args += ["--hidden", "16,16", "--batch-size", "32", "--eval-episodes", "1", "--out", str(run_dir)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "…" not in out
    assert f"│ run folder       │ {run_dir}" in out  # the settings table, whole
    assert f"aced eval {run_dir / 'best.npz'} │" in out  # the summary
    assert main(["eval", str(run_dir / "best.npz"), "--episodes", "1"]) == 0
    out = capsys.readouterr().out
    assert "…" not in out and f"aced eval: {run_dir / 'best.npz'}\n" in out and "│ Pendulum-v1 │" in out


# ---------------------------------------------------------------------------
# The README and the examples


def test_the_readme_says_the_paper_settings_only_of_commands_that_use_them():
    lines = (REPO / "README.md").read_text().splitlines()
    checked = 0
    for before, line in zip([""] + lines, lines):
        said = before.lstrip().startswith("#") and "paper's settings" in before
        said = said or "# the paper's default" in line
        if "aced train" not in line or not said:
            continue
        command = line.split("aced train", 1)[1].split("#")[0].split()
        if "--env" in command:
            i = command.index("--env")
            del command[i : i + 2]
        assert parse_train_flags(command) == {}, line
        checked += 1
    assert checked >= 2


def _figure1():
    pytest.importorskip("matplotlib")
    spec = importlib.util.spec_from_file_location("figure1", REPO / "examples" / "figure1.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_examples_write_into_a_folder_git_ignores():
    default = Path(inspect.signature(_figure1().main).parameters["path"].default)
    assert default.resolve().parent == REPO / "examples" / "out"
    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("not a git checkout")
    # and what the README's commands write when run from the repo root
    for path in (default, REPO / "curves.png", REPO / "hopper.mp4", REPO / "hopper.gif", REPO / "fig.png"):
        proc = subprocess.run(["git", "check-ignore", "-q", str(path)], cwd=REPO)
        assert proc.returncode == 0, f"{path} is not ignored by git"
