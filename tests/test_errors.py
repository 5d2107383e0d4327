"""atglab.errors: the one base class of expected errors and the CLI wrapper around it."""

from __future__ import annotations

import errno

import pytest

from atglab.config_io import ConfigError
from atglab.errors import AtgError, cli_main, one_line
from atglab.parts import TableError
from collect.logbook import RunError
from learn._replay import ReplayError
from transform._raw import DeriveError


@pytest.mark.parametrize("cls", [ConfigError, TableError, RunError, ReplayError, DeriveError])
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
