"""`python -m use COMMAND ...`: the learned models put to use.

`identify` runs identification episodes on the simulator, `identify-report` draws their figures
and table, `plan` reaches goal aspects with the models (docs/planning.md), `library-heldout`
scores a library's models on runs they never saw. Each command lives in its module, which exposes
`add_command(subparsers)` as `analyze`'s commands do; bad input is one line,
`use COMMAND: error: ...`, and exit code 2.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from atglab.cli import Parser
from atglab.errors import cli_main
from use import heldout, identify, plan, report


def build_parser() -> Parser:
    parser = Parser(
        prog="python -m use",
        description="Put learned ATGs to use: identify objects, plan towards goals.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in (identify, plan, report, heldout):
        module.add_command(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return cli_main(f"use {args.command}", lambda _: args.run(args))


if __name__ == "__main__":
    sys.exit(main())
