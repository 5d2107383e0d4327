"""`python -m transform RUN_DIR`: derive the run's features and aspects tables from its raw tables.

Exit 0 on success; 2 with a one-line message on stderr for bad input, writing nothing.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

from atglab.cli import Parser
from atglab.errors import cli_main
from atglab.views import refresh_beside, shown_path
from transform._offline import derive_tables, existing_outputs, write_tables
from transform._raw import DeriveError


def main(argv: list[str] | None = None) -> int:
    return cli_main("transform", _main, argv)


def build_parser() -> Parser:
    parser = Parser(prog="python -m transform", description=__doc__)
    parser.add_argument(
        "run_dir", type=Path, metavar="RUN_DIR", help="the run folder, data/runs/RUN_ID"
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="write the derived tables here (default: RUN_DIR)"
    )
    parser.add_argument(
        "--force", action="store_true", help="replace features/aspects tables that already exist"
    )
    return parser


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    out_dir = args.out or args.run_dir
    if not args.run_dir.is_dir():
        raise DeriveError(f"{args.run_dir}: not a run directory")
    if out_dir.exists() and not out_dir.is_dir():
        raise DeriveError(f"{out_dir}: --out is not a folder")
    clash = existing_outputs(out_dir)
    if clash and not args.force:  # fail before the (long) derivation, not after
        raise DeriveError(f"{clash[0]}: {out_dir / clash[0]} already has parts (use --force)")
    tables = derive_tables(args.run_dir)
    write_tables(out_dir, tables, replace=args.force)
    observations = tables["aspects"].num_rows  # one per action, and the one before the first
    print(
        f"transform: {observations - 1} actions ({observations} observations, "
        f"{tables['features'].num_rows} features): aspects and features written to "
        f"{shown_path(out_dir)}"
    )
    refreshed = refresh_beside(out_dir, warn=_warn)
    if refreshed:
        print(f"transform: {refreshed}")
    return 0


def _warn(message: str) -> None:
    print(f"transform: warning: {message}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
