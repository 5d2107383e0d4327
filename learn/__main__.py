"""`python -m learn replay RUN_DIR --reward NAME`, `python -m learn library RUN_DIR... --out DIR`
(the rule studies are development aids: `python -m lab`).

Each command lives in its module (`replay` in learn/_run.py, `library` in learn/library.py), which
exposes `add_command(subparsers)`, as `analyze`'s commands do. Exit codes: 0 done; 2 bad input
(one line on stderr, nothing written); 1 with --check when the replay does not reproduce the
logged reward/value (nothing written).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from atglab.errors import cli_main
from learn import _run, library


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m learn")
    subparsers = parser.add_subparsers(dest="command", required=True)
    for module in (_run, library):
        module.add_command(subparsers)
    args = parser.parse_args(argv)
    return cli_main(f"learn {args.command}", lambda _: args.run(args))


if __name__ == "__main__":
    sys.exit(main())
