"""`python -m learn replay RUN_DIR --reward NAME`, `python -m learn library RUN_DIR... --out DIR`
(the rule studies are development aids: `python -m lab`).

Exit codes: 0 done; 2 bad input (one line on stderr, nothing written); 1 with --check when the
replay does not reproduce the logged reward/value (nothing written).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from atglab.errors import AtgError, cli_main, one_line
from learn._replay import ReplayMismatch
from learn._rewards import REWARDS
from learn._run import load_config, replay_run


def main(argv: Sequence[str] | None = None) -> int:
    return cli_main("learn", _main, argv)


def _main(argv: Sequence[str] | None) -> int:
    parser = argparse.ArgumentParser(prog="python -m learn")
    sub = parser.add_subparsers(dest="command", required=True)
    rp = sub.add_parser("replay", help="rebuild the ATG and value trace from RUN_DIR/experiences")
    rp.add_argument("run_dir", type=Path)
    rp.add_argument("--reward", required=True, choices=list(REWARDS))
    rp.add_argument("--config", type=Path, help="learner config JSON (default: manifest.json)")
    rp.add_argument(
        "--check", action="store_true", help="fail unless the logged reward/value are reproduced"
    )
    lp = sub.add_parser(
        "library", help="each run's learned ATG as an object's forward model, with provenance"
    )
    lp.add_argument("run_dirs", type=Path, nargs="+", metavar="RUN_DIR")
    lp.add_argument("--out", type=Path, default=Path("data/models"))
    lp.add_argument(
        "--budget", type=int, default=None, help="replay only the first N actions (default: all)"
    )
    args = parser.parse_args(argv)

    if args.command == "library":
        from learn.library import LibraryError, build_library

        try:
            models = build_library(args.run_dirs, args.out, args.budget)
        except LibraryError as exc:
            print(f"learn library: error: {' '.join(str(exc).split())}", file=sys.stderr)
            return 2
        for m in models:
            p = m.provenance
            print(
                f"{m.object}: {len(m.aspects)} aspects, {len(m.edges)} edges from {p.run_id} "
                f"({p.policy}, {p.reward}, rule {p.rule}, {p.budget} actions) "
                f"-> {args.out / m.object}"
            )
        return 0
    try:
        config = load_config(args.run_dir, args.config)
        written = replay_run(args.run_dir, args.reward, config, check=args.check)
    except ReplayMismatch as exc:
        print(f"learn replay: error: {one_line(exc)}", file=sys.stderr)
        return 1
    except (AtgError, OSError) as exc:
        print(f"learn replay: error: {one_line(exc)}", file=sys.stderr)
        return 2
    print(f"learn replay: wrote {len(written)} files under {args.run_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
