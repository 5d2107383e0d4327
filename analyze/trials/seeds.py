"""`python -m analyze seeds`: the per-trial seeds of a root seed, as params.yaml entries."""

from __future__ import annotations

import argparse
import sys

from analyze.trials.plan import TrialDefaults
from atglab import cli
from atglab.seeding import spawn_seeds


def seeds_yaml(root_seed: int, trials: int) -> str:
    """The `root_seed` and `trials` entries of params.yaml (dvc), one seed per trial index."""
    lines = [
        f"root_seed: {root_seed}",
        f"trials:  # python -m analyze seeds --root-seed {root_seed} --trials {trials}",
    ]
    lines += [
        f"  - {{t: {k}, seed: {seed}}}" for k, seed in enumerate(spawn_seeds(root_seed, trials))
    ]
    return "\n".join(lines) + "\n"


def add_command(subparsers: argparse._SubParsersAction) -> None:
    """Register `seeds` with the `python -m analyze` parser."""
    parser = subparsers.add_parser(
        "seeds",
        help="print the per-trial seeds of a root seed (for params.yaml)",
        description="Print the per-trial seeds that `table` and `figures` derive from "
        "--root-seed, as the params.yaml entries the dvc pipeline reads.",
    )
    cli.add_options(parser, TrialDefaults, only=("root_seed", "trials"))
    parser.set_defaults(run=_run_seeds)


def _run_seeds(args: argparse.Namespace) -> int:
    sys.stdout.write(seeds_yaml(args.root_seed, args.trials))
    return 0
