"""The command-line options that `table`, `figures` and `sweep` share, and their parsing.

Which trials and where (`add_trial_options`, from `TrialDefaults`), where and how wide they run
(`ExecutorSettings`: the flags of `sweep`, the `[executor]` table of the --config file of `table`
and `figures`), what they are evaluated against (`add_evaluation_options`), and the argparse
types; each `*_from_args` turns the parsed flags into the objects the commands use.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from analyze.trials.executors import Executor, executor_for
from analyze.trials.plan import TrialDefaults, TrialError, TrialRun, run_root
from analyze.trials.ray_executor import RayExecutor, RayUnavailable, ray_module
from analyze.trials.runner import run_trials
from analyze.truth.ground_truth import DEFAULT_DIR
from atglab import cli
from atglab.argtypes import positive_int
from atglab.config_io import ConfigError, from_dict, load_toml
from atglab.views import DEFAULT_RUNS
from collect.checks import config_from_data
from collect.settings import DEFAULT_STEPS, CollectConfig

DEFAULT_TRUTH = DEFAULT_DIR  # analyze.truth.ground_truth writes it there
DEFAULT_OUT = Path("data/results")
EXECUTORS = ("local", "ray")


@dataclass(frozen=True)
class ExecutorSettings:
    """Where the runs go besides --workers: `sweep`'s flags, or table's and figures' [executor]."""

    kind: str = cli.option(
        "local",
        "local: a process pool on this machine; ray: one Ray task per run "
        '(needs pip install -e ".[cluster]")',
        flag="--executor",
        choices=EXECUTORS,
    )
    address: str | None = cli.option(
        None,
        "with --executor ray: a cluster to join, 'auto' or HOST:PORT of a `ray start` head "
        "(default: a local Ray with --workers CPUs, started for this command)",
    )
    cpus_per_task: float = cli.option(1.0, "with --executor ray: CPUs each run asks for")

    def __post_init__(self) -> None:
        if self.kind not in EXECUTORS:
            raise ValueError(f"kind must be one of {', '.join(EXECUTORS)}, got {self.kind!r}")


def add_executor_options(parser: argparse.ArgumentParser) -> None:
    """--workers, --executor, --address, --cpus-per-task: where and how wide the runs go."""
    add_workers_option(parser)
    cli.add_options(parser, ExecutorSettings)


def add_workers_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=1,
        help="runs at once: local processes, or the CPUs of a local Ray (1: in-process)",
    )


def executor_from_args(args: argparse.Namespace) -> Executor:
    """The executor the flags of `add_executor_options` ask for; TrialError if they clash."""
    return executor_from(cli.from_args(ExecutorSettings, args), args.workers)


def executor_from(settings: ExecutorSettings, workers: int) -> Executor:
    """The executor `settings` and `workers` ask for; TrialError if they clash."""
    if settings.kind == "local":
        if settings.address is not None:
            raise TrialError("--address joins a Ray cluster: it needs --executor ray")
        return executor_for(workers)
    if not settings.cpus_per_task > 0:
        raise TrialError(f"--cpus-per-task must be > 0, got {settings.cpus_per_task}")
    try:
        ray_module()
    except RayUnavailable as exc:
        raise TrialError(str(exc)) from None
    if settings.address is not None:
        return RayExecutor(address=settings.address, cpus_per_task=settings.cpus_per_task)
    return RayExecutor(num_cpus=workers, cpus_per_task=settings.cpus_per_task)


def load_trial_config(path: Path | None) -> tuple[CollectConfig, ExecutorSettings]:
    """The --config file of `table` and `figures`: the runs' collect config, and where they run
    (an optional [executor] table: kind, address, cpus_per_task)."""
    if path is None:
        return CollectConfig(), ExecutorSettings()
    data = load_toml(path)
    table = data.pop("executor", {})
    try:
        if not isinstance(table, dict):
            raise ConfigError(f"executor: expected a table of fields, got {table!r}")
        settings = from_dict(ExecutorSettings, table, "executor")
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from exc
    return config_from_data(data, path), settings


def add_trial_options(parser: argparse.ArgumentParser, steps: int = DEFAULT_STEPS) -> None:
    """The flags `table` and `figures` share: which trials, where, and how to run them."""
    cli.add_options(parser, TrialDefaults, only=("trials", "root_seed", "prefix"))
    # None, so that a command can tell "not given" (e.g. take the budget from RUN_DIR...).
    parser.add_argument(
        "--steps",
        type=positive_int,
        default=None,
        help=f"actions per run, the step budget (default: {steps})",
    )
    add_workers_option(parser)
    parser.add_argument("--runs", default=DEFAULT_RUNS, help="folder of run folders")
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
        metavar="FILE.toml",
        help="collect config for the runs (python -m collect --config), and an optional "
        "[executor] table: kind = 'local' or 'ray', address, cpus_per_task (docs/sweeps.md)",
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
        config, settings = load_trial_config(args.config)
    except ConfigError as exc:
        raise TrialError(str(exc)) from None
    trials = cli.from_args(TrialDefaults, args)
    return run_trials(
        policies,
        trials.trials,
        steps,
        actions,
        trials.root_seed,
        run_root(args.runs),
        executor_from(settings, args.workers),
        config,
        prefix=trials.prefix,
        reuse_only=args.reuse_only,
        force=args.force,
        progress=not args.quiet,
    )


def add_run_dirs_option(parser: argparse.ArgumentParser, help: str) -> None:
    """RUN_DIR...: explicit runs instead of planned trials (an empty list when none given)."""
    parser.add_argument("run_dirs", type=Path, nargs="*", metavar="RUN_DIR", help=help)


def add_evaluation_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--truth", type=Path, default=DEFAULT_TRUTH, help="ground-truth folder")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder")
    cli.add_options(parser, TrialDefaults, only=("every",))
