"""`python -m learn replay RUN_DIR --reward NAME` and `python -m learn compare` (stand-in study).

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
    cp = sub.add_parser("compare", help="selection rules vs random on the geometric stand-in")
    cp.add_argument("--steps", type=int, nargs="+", default=[100, 300])
    cp.add_argument("--seeds", type=int, default=5)
    cp.add_argument("--reward", default="diffvar", choices=list(REWARDS))
    args = parser.parse_args(argv)

    if args.command == "compare":
        from learn.compare import main as compare_main  # the stand-in is a dev aid; load on demand

        return compare_main(args.steps, args.seeds, args.reward)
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
