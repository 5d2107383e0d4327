"""The command-line options that `table`, `figures` and `sweep` share, and their parsing.

Which trials and where (`add_trial_options`), where and how wide they run
(`add_executor_options`), what they are evaluated against (`add_evaluation_options`), and the
argparse types; each `*_from_args` turns the parsed flags into the objects the commands use.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from pathlib import Path

from analyze.trials.executors import Executor, executor_for
from analyze.trials.plan import TRIALS, TrialError, TrialRun, run_root
from analyze.trials.ray_executor import RayExecutor, RayUnavailable, ray_module
from analyze.trials.runner import run_trials
from analyze.truth.ground_truth import DEFAULT_DIR
from atglab.argtypes import non_negative_int, positive_int
from atglab.config_io import ConfigError
from atglab.views import DEFAULT_RUNS
from collect.checks import load_config
from collect.settings import DEFAULT_STEPS, parse_actions

DEFAULT_TRUTH = DEFAULT_DIR  # analyze.truth.ground_truth writes it there
DEFAULT_OUT = Path("data/results")
EXECUTORS = ("local", "ray")


def add_executor_options(parser: argparse.ArgumentParser) -> None:
    """--workers, --executor, --address, --cpus-per-task: where and how wide the runs go."""
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=1,
        help="runs at once: local processes, or the CPUs of a local Ray (default: 1, in-process)",
    )
    parser.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="local",
        help="local: a process pool on this machine (default); ray: one Ray task per run "
        '(needs pip install -e ".[cluster]")',
    )
    parser.add_argument(
        "--address",
        default=None,
        help="with --executor ray: a cluster to join, 'auto' or HOST:PORT of a `ray start` "
        "head (default: a local Ray with --workers CPUs, started for this command)",
    )
    parser.add_argument(
        "--cpus-per-task",
        type=float,
        default=1.0,
        help="with --executor ray: CPUs each run asks for (default: 1)",
    )


def executor_from_args(args: argparse.Namespace) -> Executor:
    """The executor the flags of `add_executor_options` ask for; TrialError if they clash."""
    if args.executor == "local":
        if args.address is not None:
            raise TrialError("--address joins a Ray cluster: it needs --executor ray")
        return executor_for(args.workers)
    if not args.cpus_per_task > 0:
        raise TrialError(f"--cpus-per-task must be > 0, got {args.cpus_per_task}")
    try:
        ray_module()
    except RayUnavailable as exc:
        raise TrialError(str(exc)) from None
    if args.address is not None:
        return RayExecutor(address=args.address, cpus_per_task=args.cpus_per_task)
    return RayExecutor(num_cpus=args.workers, cpus_per_task=args.cpus_per_task)


def add_trial_options(parser: argparse.ArgumentParser, steps: int = DEFAULT_STEPS) -> None:
    """The flags `table` and `figures` share: which trials, where, and how to run them."""
    parser.add_argument(
        "--trials",
        type=positive_int,
        default=TRIALS.trials,
        help=f"trials per policy (default: {TRIALS.trials})",
    )
    # None, so that a command can tell "not given" (e.g. take the budget from --run-dirs).
    parser.add_argument(
        "--steps",
        type=positive_int,
        default=None,
        help=f"actions per run, the step budget (default: {steps})",
    )
    parser.add_argument(
        "--root-seed",
        type=non_negative_int,
        default=TRIALS.root_seed,
        help=f"root seed; trial k's seed is its k-th child (default: {TRIALS.root_seed})",
    )
    add_executor_options(parser)
    parser.add_argument(
        "--runs",
        default=DEFAULT_RUNS,
        help=f"folder of run folders (default: {DEFAULT_RUNS})",
    )
    parser.add_argument(
        "--prefix",
        default=TRIALS.prefix,
        help=f"run folder prefix: RUNS/PREFIX-POLICY-ACTIONS-tK (default: {TRIALS.prefix})",
    )
    parser.add_argument(
        "--reuse-only",
        action="store_true",
        help="never collect: every run must exist and be complete (dvc)",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="overwrite run folders that exist but differ from the plan",
    )
    parser.add_argument(
        "--config",
        type=Path,
        default=None,
        help="collect config TOML for the runs (see python -m collect)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def trial_runs_from_args(
    args: argparse.Namespace,
    policies: Sequence[str],
    actions: tuple[str, ...],
    steps: int | Mapping[str, int],
) -> list[TrialRun]:
    """`run_trials` as the shared flags ask; TrialError for bad input or a clash."""
    try:
        config = load_config(args.config)
    except ConfigError as exc:
        raise TrialError(str(exc)) from None
    return run_trials(
        policies,
        args.trials,
        steps,
        actions,
        args.root_seed,
        run_root(args.runs),
        executor_from_args(args),
        config,
        prefix=args.prefix,
        reuse_only=args.reuse_only,
        force=args.force,
        progress=not args.quiet,
    )


def parse_action_set(text: str) -> tuple[str, ...]:
    try:
        return parse_actions(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_run_dirs_option(parser: argparse.ArgumentParser, help: str) -> None:
    """--run-dirs RUN_DIR...: explicit runs instead of planned trials (None when not given)."""
    parser.add_argument(
        "--run-dirs", type=Path, nargs="+", default=None, metavar="RUN_DIR", help=help
    )


def add_evaluation_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--truth",
        type=Path,
        default=DEFAULT_TRUTH,
        help=f"ground-truth folder (default: {DEFAULT_TRUTH})",
    )
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default: {DEFAULT_OUT})"
    )
    parser.add_argument(
        "--every",
        type=positive_int,
        default=TRIALS.every,
        help=f"checkpoint spacing in actions (default: {TRIALS.every})",
    )
