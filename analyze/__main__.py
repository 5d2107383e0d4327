"""`python -m analyze COMMAND ...`: a thin dispatcher over the analyze modules.

Each command lives in its own module, which exposes `add_command(subparsers)`; that registers a
subparser and sets `run` (a function of the parsed arguments returning the exit code).
"""

from __future__ import annotations

import argparse
import sys

from analyze import (
    compare,
    figures,
    ground_truth,
    identify,
    identify_report,
    objects_report,
    offline_world,
    seeds,
    sql,
    sweep,
    table,
)

# Each module registers its own subcommand.
_COMMANDS = (
    sql,
    ground_truth,
    offline_world,
    table,
    figures,
    sweep,
    compare,
    seeds,
    identify,
    identify_report,
    objects_report,
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m analyze", description="Evaluate and query atg-lab runs."
    )
    subparsers = parser.add_subparsers(metavar="COMMAND", required=True)
    for module in _COMMANDS:
        module.add_command(subparsers)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
