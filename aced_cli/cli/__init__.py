"""The ``aced`` command: a thin Typer adapter that builds settings and calls one function per command.

Every error a user can cause ends in one sentence on stderr and exit code 2.
"""

from __future__ import annotations

import sys
import warnings

import typer

from ..errors import AcedError
from . import bandit, bench, evaluate, results, sweep, train
from .common import NoArgsIsHelpError, UsageError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="ACED: actor-critic with generalized energy distance (NeurIPS 2020), in pure NumPy.",
)


app.command()(train.train)
# the commands after ``train``, in the order ``aced --help`` lists them: each module holds one
# command's options and what it prints; the work is the library's
app.command("eval")(evaluate.eval_)
app.command()(bandit.bandit)
app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})(sweep.sweep)
app.command()(results.report)
app.command()(results.plot)
app.command()(results.info)
app.command()(results.collect)
app.command()(bench.bench)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``aced`` command: an error a user can cause becomes one sentence and its
    exit code (2 for bad input, 3 for a diverged run, 130 or 143 for a signal)."""
    from ..errors import AcedWarning, one_line
    from ..training.runtime import check_environment

    try:
        # not standalone: a usage error (unknown option, a value of the wrong type) is ours to print
        with warnings.catch_warnings():  # each AcedWarning as one line on stderr, every time
            warnings.simplefilter("always", AcedWarning)
            warnings.showwarning = one_line
            check_environment()  # every command: the kernel sets and numba switch it runs with
            code = app(args=argv, prog_name="aced", standalone_mode=False)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except NoArgsIsHelpError as exc:  # the help is printed already
        return exc.exit_code
    except UsageError as exc:
        where = exc.ctx.command_path if exc.ctx is not None else "aced"
        print(f"aced: error: {exc.format_message().rstrip('.')} (see {where} --help)", file=sys.stderr)
        return 2
    except AcedError as exc:
        print(f"aced: {exc.label}{exc}", file=sys.stderr)
        # below the sentence, what is the user's to read: the traceback of their own env's code (EnvFailure)
        print(getattr(exc, "details", ""), end="", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("aced: interrupted", file=sys.stderr)
        return 130
    return code if isinstance(code, int) else 0  # a command's typer.Exit(code), else success


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
