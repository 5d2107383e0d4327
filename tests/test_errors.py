"""atglab.errors: the one base class of expected errors and the CLI wrapper around it."""

from __future__ import annotations

import errno

import pytest

from analyze import __main__ as analyze_cli
from analyze.paper.stats import TableError as AnalyzeTableError
from analyze.scores.compare import CompareError
from analyze.scores.error_trace import TraceError
from analyze.sweeps.spec import SpecError
from analyze.trials.plan import TrialError
from analyze.truth.ground_truth import TruthError
from atglab.config_io import ConfigError
from atglab.errors import AtgError, cli_main, one_line
from atglab.parts import TableError
from collect.logbook import RunError
from lab import __main__ as lab_cli
from learn import __main__ as learn_cli
from learn._replay import ReplayError
from learn.library import LibraryError
from transform._raw import DeriveError
from use import __main__ as use_cli

MODULE_ERRORS = [ConfigError, TableError, RunError, ReplayError, DeriveError, LibraryError]
MODULE_ERRORS += [CompareError, TraceError, TruthError, SpecError, AnalyzeTableError, TrialError]


@pytest.mark.parametrize("cls", MODULE_ERRORS)
def test_module_errors_share_the_base_and_stay_value_errors(cls) -> None:
    assert issubclass(cls, AtgError) and issubclass(cls, ValueError)


def test_one_line_joins_lines_and_names_the_file() -> None:
    assert one_line(AtgError("a\n  b\n")) == "a b"
    full = OSError(errno.ENOSPC, "No space left on device", "/x/part.parquet")
    assert one_line(full) == "/x/part.parquet: No space left on device"


def test_cli_main_turns_expected_errors_into_one_line_and_exit_2(capsys) -> None:
    def bad(argv):
        raise TableError("runs/r/frames/part-00001.parquet: not a readable Parquet part\n(x)")

    assert cli_main("prog", bad, []) == 2
    err = capsys.readouterr().err
    assert err == "prog: error: runs/r/frames/part-00001.parquet: not a readable Parquet part (x)\n"

    def full(argv):
        raise OSError(errno.ENOSPC, "No space left on device", "f")

    assert cli_main("prog", full) == 2
    assert capsys.readouterr().err == "prog: error: f: No space left on device\n"


def test_cli_main_interrupt_and_bugs() -> None:
    def interrupted(argv):
        raise KeyboardInterrupt

    assert cli_main("prog", interrupted) == 130

    def bug(argv):
        raise ZeroDivisionError

    with pytest.raises(ZeroDivisionError):  # a bug keeps its traceback
        cli_main("prog", bug)
    assert cli_main("prog", lambda argv: 0, ["x"]) == 0


# Bad input each command finds before any work: all reach the one cli_main of their dispatcher.
BAD_INPUT = [
    (use_cli, "use identify", ["identify", "--episodes", "0"], "--episodes must be >= 1"),
    (use_cli, "use identify", ["identify", "--threshold", "2"], "threshold must be in"),
    (analyze_cli, "analyze ground-truth", ["ground-truth", "--grasp-grid", "1,2"], "three counts"),
    (
        analyze_cli,
        "analyze ground-truth",
        ["ground-truth", "--lift-map-grid", "21,-1"],
        "--lift-map-grid needs two counts",
    ),
    (analyze_cli, "analyze offline-agreement", ["offline-agreement", "--orbits", "-1"], ">= 0"),
    (analyze_cli, "analyze compare", ["compare", "RUN", "--rewards", "nope"], "known: diffvar"),
    (learn_cli, "learn library", ["library", "no/such/run"], "no/such/run"),
    (lab_cli, "lab offline", ["offline", "--seeds", "1"], "--seeds must be >= 2"),
]


@pytest.mark.parametrize(("cli", "prog", "argv", "says"), BAD_INPUT)
def test_commands_report_bad_input_through_cli_main(
    cli, prog, argv, says, tmp_path, monkeypatch, capsys
) -> None:
    monkeypatch.chdir(tmp_path)  # any default output folder would land here
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{prog}: error: ") and says in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []  # nothing written
