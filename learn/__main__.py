"""`python -m learn replay RUN_DIR --reward NAME`, `python -m learn library RUN_DIR... --out DIR`
(the rule studies are development aids: `python -m lab`).

Each command lives in its module (`replay` in learn/_run.py, `library` in learn/library.py), which
exposes `add_command(subparsers)`, as `analyze`'s commands do. Exit codes: 0 done; 2 bad input
(one line on stderr, nothing written); 1 with --check when the replay does not reproduce the
logged reward/value (nothing written).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from atglab.cli import Parser
from atglab.errors import cli_main
from learn import _run, library


def build_parser() -> Parser:
    parser = Parser(prog="python -m learn", description=__doc__.split("\n\n")[0])
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in (_run, library):
        module.add_command(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return cli_main(f"learn {args.command}", lambda _: args.run(args))


if __name__ == "__main__":
    sys.exit(main())
