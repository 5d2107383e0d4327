"""Trials: many collection runs, paired by seed, executed (or reused) on a pluggable executor.

Seeding. One root seed gives the per-trial seeds (`atglab.seeding.spawn_seeds`); trial k uses the
same seed for every policy and action set. The seed fixes the cube's placement and yaw, the sensor
and execution noise and the policy's own draws, so trial k of imsl and of random face the same
world: a paired design, where the policy is the only difference between the two runs of a trial.
(The table still uses Welch's unpaired t-test, as the paper does.) Seed k does not depend on the
number of trials, so adding trials keeps the existing ones.

Run folders are RUNS/{prefix}-{policy}-{actions}-t{k} (e.g. data/runs/trial-imsl-orbit-t0). A
folder whose manifest says `complete` with the same seed, policy, step budget, action set and
collect config is reused as it is (the code version is not compared: a reused run is data, and
the analysis replays it with today's learner); an interrupted one is resumed; one that differs is
an error unless `force`, which overwrites it.

Executors. `Executor.map(fn, tasks)` returns the results in task order. `InlineExecutor` runs in
this process (tests, one worker); `LocalProcessPool` runs tasks in worker processes started with
"forkserver" (or "spawn"), never plain fork: a forked child would inherit the parent's MuJoCo and
EGL state. Anything with the same `map` (a cluster, a queue) can stand in.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, TypeVar

from tqdm import tqdm

from analyze.error_trace import RunInfo, TraceError, read_run_info
from atglab.config_io import ConfigError, to_dict
from atglab.seeding import spawn_seeds
from collect.settings import (
    ACTION_SETS,
    DEFAULT_STEPS,
    CollectConfig,
    load_config,
    parse_actions,
)
from learn import POLICIES

T = TypeVar("T")
R = TypeVar("R")

DEFAULT_RUNS = Path("data/runs")
START_METHODS = ("forkserver", "spawn")


class TrialError(ValueError):
    """A trial cannot be run or reused as asked; the message is one line."""


class Executor(Protocol):
    def map(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[R]:
        """Apply `fn` to every task; yield the results in task order."""
        ...


class InlineExecutor:
    """Runs every task here, one after another (tests, or a single worker)."""

    def map(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[R]:
        for task in tasks:
            yield fn(task)


@dataclass(frozen=True)
class LocalProcessPool:
    """A process pool on this machine; `fn` and the tasks must be picklable."""

    workers: int
    start_method: str = "forkserver"

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        if self.start_method not in START_METHODS:
            raise ValueError(f"start_method must be one of {', '.join(START_METHODS)}")

    def map(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[R]:
        if not tasks:
            return
        context = multiprocessing.get_context(self.start_method)
        with ProcessPoolExecutor(min(self.workers, len(tasks)), mp_context=context) as pool:
            futures = [pool.submit(fn, task) for task in tasks]
            try:
                for future in futures:
                    yield future.result()
            finally:
                for future in futures:  # after a failure, don't start the trials still queued
                    future.cancel()


def executor_for(workers: int) -> Executor:
    """One worker runs inline (no process start-up); more use a local process pool."""
    return InlineExecutor() if workers == 1 else LocalProcessPool(workers)


@dataclass(frozen=True)
class TrialSpec:
    """One run of one policy with one action set for trial index `trial`."""

    policy: str
    actions: tuple[str, ...]
    trial: int
    seed: int
    steps: int
    run_dir: Path

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f"policy must be one of {', '.join(POLICIES)}, got {self.policy!r}")
        if self.actions not in ACTION_SETS.values():
            raise ValueError(f"unknown action set {self.actions!r}")
        if self.steps < 1 or self.trial < 0:
            raise ValueError("steps must be >= 1 and trial >= 0")


@dataclass(frozen=True)
class TrialRun:
    spec: TrialSpec
    reused: bool  # True: an existing complete run was used as it is

    @property
    def run_dir(self) -> Path:
        return self.spec.run_dir


def actions_slug(actions: Sequence[str]) -> str:
    """'orbit' or 'orbit-grasp': the action set as it appears in run folder names."""
    return "-".join(a.lower() for a in actions)


def action_set_name(actions: Sequence[str]) -> str:
    """'orbit' or 'orbit,grasp': the action set as `--actions` spells it."""
    return ",".join(a.lower() for a in actions)


def run_name(prefix: str, policy: str, actions: Sequence[str], trial: int) -> str:
    return f"{prefix}-{policy}-{actions_slug(actions)}-t{trial}"


def plan_trials(
    policies: Sequence[str],
    trials: int,
    steps: int,
    actions: tuple[str, ...],
    root_seed: int,
    runs_root: Path,
    prefix: str = "trial",
) -> list[TrialSpec]:
    """Every (trial, policy) run, trial-major; trial k's seed is the k-th child of the root."""
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    seeds = spawn_seeds(root_seed, trials)
    return [
        TrialSpec(
            policy,
            actions,
            k,
            seeds[k],
            steps,
            Path(runs_root) / run_name(prefix, policy, actions, k),
        )
        for k in range(trials)
        for policy in policies
    ]


def _config_view(config: CollectConfig) -> dict:
    # What the manifest stores: to_dict, through JSON (tuples become lists).
    return json.loads(json.dumps(to_dict(config)))


def _mismatch(info: RunInfo, spec: TrialSpec, config: CollectConfig) -> str | None:
    wanted = {
        "seed": spec.seed,
        "policy": spec.policy,
        "steps": spec.steps,
        "actions": spec.actions,
        "config": _config_view(config),
    }
    got = {
        "seed": info.seed,
        "policy": info.policy,
        "steps": info.steps,
        "actions": info.actions,
        "config": info.config,
    }
    for key, value in wanted.items():
        if got[key] != value:
            shown = ("(differs)", "") if key == "config" else (got[key], f", wanted {value}")
            return f"{key} {shown[0]}{shown[1]}"
    return None


def decide(spec: TrialSpec, config: CollectConfig, force: bool = False) -> str:
    """'reuse', 'resume', 'collect' or 'overwrite' for `spec`'s folder; TrialError if it clashes."""
    folder = spec.run_dir
    if not (folder / "manifest.json").exists():
        if folder.exists() and any(folder.iterdir()):
            if force:
                return "overwrite"
            raise TrialError(
                f"{folder}: not empty and has no manifest; pass --force to overwrite it"
            )
        return "collect"
    try:
        info = read_run_info(folder)
    except TraceError as exc:
        if force:
            return "overwrite"
        raise TrialError(f"{exc}; pass --force to overwrite it") from exc
    problem = _mismatch(info, spec, config)
    if problem:
        if force:
            return "overwrite"
        raise TrialError(
            f"{folder}: existing run has {problem}; pass --force to overwrite it "
            f"or use another --runs/--prefix"
        )
    return "reuse" if info.status == "complete" else "resume"


@dataclass(frozen=True)
class _Task:
    spec: TrialSpec
    config: CollectConfig
    mode: str  # collect | resume | overwrite


def _collect(task: _Task) -> Path:
    """Worker side: run one trial (imports the simulator here, in the worker)."""
    from collect.collector import RunRequest, collect_run
    from collect.logbook import RunError

    spec = task.spec
    request = RunRequest(
        out=spec.run_dir,
        steps=spec.steps,
        seed=spec.seed,
        policy=spec.policy,
        actions=spec.actions,
        config=task.config,
        recording=False,
        resume=task.mode == "resume",
        force=task.mode == "overwrite",
        progress=False,
    )
    try:
        outcome = collect_run(request)
    except RunError as exc:
        raise TrialError(str(exc)) from None  # a plain message pickles back from a worker
    if outcome.interrupted:
        raise TrialError(
            f"{spec.run_dir}: interrupted after "
            f"{outcome.manifest.steps_committed} actions; rerun to resume it"
        )
    return spec.run_dir


def collect_trial(spec: TrialSpec, config: CollectConfig, mode: str) -> Path:
    """Collect one trial in this process, `mode` as `decide` returned it (not 'reuse')."""
    return _collect(_Task(spec, config, mode))


def run_trials(
    policies: Sequence[str],
    trials: int,
    steps: int,
    actions: tuple[str, ...],
    root_seed: int,
    runs_root: Path,
    executor: Executor,
    config: CollectConfig,
    *,
    prefix: str = "trial",
    reuse_only: bool = False,
    force: bool = False,
    progress: bool = True,
) -> list[TrialRun]:
    """Run (or reuse) every trial of every policy; returns them in plan order.

    Every folder is checked before anything runs, so a clash fails fast. With `reuse_only`
    (the dvc pipeline, whose collect stages made the runs) a missing or incomplete run is an
    error instead of being collected.
    """
    specs = plan_trials(policies, trials, steps, actions, root_seed, runs_root, prefix)
    modes = [decide(spec, config, force) for spec in specs]
    if reuse_only:
        for spec, mode in zip(specs, modes, strict=True):
            if mode != "reuse":
                raise TrialError(
                    f"{spec.run_dir}: no complete run with seed {spec.seed} "
                    f"(--reuse-only; collect it first, e.g. dvc repro)"
                )
    tasks = [_Task(s, config, m) for s, m in zip(specs, modes, strict=True) if m != "reuse"]
    bar = tqdm(
        total=len(specs),
        initial=len(specs) - len(tasks),
        unit="trial",
        desc=f"trials {action_set_name(actions)}",
        disable=not progress,
        dynamic_ncols=True,
    )
    try:
        for _ in executor.map(_collect, tasks):
            bar.update(1)
    finally:
        bar.close()
    return [TrialRun(s, m == "reuse") for s, m in zip(specs, modes, strict=True)]


# ------------------------------------------------------------------- shared CLI options
def add_trial_options(
    parser: argparse.ArgumentParser, trials: int = 5, steps: int = DEFAULT_STEPS
) -> None:
    """The flags `table` and `figures` share: which trials, where, and how to run them."""
    parser.add_argument(
        "--trials", type=positive_int, default=trials, help=f"trials per policy (default: {trials})"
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
        default=0,
        help="root seed; trial k's seed is its k-th child (default: 0)",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=1,
        help="trials run at once, one process each (default: 1, in-process)",
    )
    parser.add_argument(
        "--runs",
        type=Path,
        default=DEFAULT_RUNS,
        help=f"folder of run folders (default: {DEFAULT_RUNS})",
    )
    parser.add_argument(
        "--prefix",
        default="trial",
        help="run folder prefix: RUNS/PREFIX-POLICY-ACTIONS-tK (default: trial)",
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
    args: argparse.Namespace, policies: Sequence[str], actions: tuple[str, ...], steps: int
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
        args.runs,
        executor_for(args.workers),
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


def positive_int(text: str) -> int:
    value = _integer(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def non_negative_int(text: str) -> int:
    value = _integer(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None


# ------------------------------------------------------------------------ `seeds`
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
    parser.add_argument("--root-seed", type=non_negative_int, default=0)
    parser.add_argument("--trials", type=positive_int, default=5)
    parser.set_defaults(run=_run_seeds)


def _run_seeds(args: argparse.Namespace) -> int:
    sys.stdout.write(seeds_yaml(args.root_seed, args.trials))
    return 0
