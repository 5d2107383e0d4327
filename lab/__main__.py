"""`python -m lab COMMAND ...`: the development studies (see lab/__init__.py)."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from atglab.cli import Parser, command_parser, run_command
from lab import aspect_survey, completeness, grasp_map, lift_offline, offline_study, ring_widths


def build_parser() -> Parser:
    return command_parser(
        "lab",
        __doc__.split("\n")[0],
        (offline_study, lift_offline, aspect_survey, grasp_map, completeness, ring_widths),
    )


def main(argv: Sequence[str] | None = None) -> int:
    return run_command(build_parser(), "lab", argv)


if __name__ == "__main__":
    sys.exit(main())
