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
EGL state. Its workers die with the command (analyze.lifeline), and a task whose worker died is
run again (up to `max_retries` times). `analyze.ray_executor.RayExecutor` runs one Ray task per
trial, on a local Ray or a cluster (`--executor ray --address ...`). Anything with the same `map`
can stand in.

Retries are safe because a trial task is idempotent: the worker decides again, from the folder as
it finds it, whether to collect, resume or reuse (`decide`), so a task re-run after its worker
died resumes the run it had started (`--resume` semantics: the result is byte-identical to an
undisturbed run) instead of refusing a folder that now exists.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, TypeVar

from tqdm import tqdm

from analyze.error_trace import RunInfo, TraceError, read_run_info
from analyze.lifeline import die_with
from atglab.argtypes import non_negative_int, positive_int
from atglab.config_io import ConfigError, to_dict
from atglab.manifest import manifest_path
from atglab.seeding import spawn_seeds
from atglab.version import code_version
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
    """A process pool on this machine; `fn` and the tasks must be picklable.

    Workers die with this process (analyze.lifeline). A worker that dies mid-task breaks the whole
    pool (concurrent.futures' rule), so the pool is started again for the tasks without a result,
    at most `max_retries` times; the tasks must therefore be safe to run again.
    """

    workers: int
    start_method: str = "forkserver"
    max_retries: int = 3

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        if self.start_method not in START_METHODS:
            raise ValueError(f"start_method must be one of {', '.join(START_METHODS)}")
        if self.max_retries < 0:
            raise ValueError(f"max_retries must be >= 0, got {self.max_retries}")

    def map(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[R]:
        context = multiprocessing.get_context(self.start_method)
        remaining = list(range(len(tasks)))  # still to yield, in task order
        finished: dict[int, R] = {}  # results that arrived before a pool broke
        deaths = 0
        while remaining:
            to_run = [i for i in remaining if i not in finished]
            pool = ProcessPoolExecutor(
                max(1, min(self.workers, len(to_run))),
                mp_context=context,
                initializer=die_with,
                initargs=(os.getpid(),),
            )
            futures = {i: pool.submit(fn, tasks[i]) for i in to_run}
            try:
                while remaining:
                    i = remaining[0]
                    result = finished.pop(i) if i in finished else futures[i].result()
                    remaining.pop(0)
                    yield result
            except BrokenProcessPool:
                deaths += 1
                if deaths > self.max_retries:
                    raise TrialError(
                        f"a worker process died {deaths} times (killed, or out of memory); "
                        f"gave up after {self.max_retries} retries"
                    ) from None
                for i, future in futures.items():
                    if future.done() and not future.cancelled() and future.exception() is None:
                        finished[i] = future.result()
            finally:
                for future in futures.values():  # after a failure, don't start the tasks queued
                    future.cancel()
                pool.shutdown(wait=True, cancel_futures=True)


# URI schemes of object stores that pyarrow.fs reaches; a run root must be a file system path.
_OBJECT_STORES = ("s3", "gs", "gcs", "abfs", "az", "hdfs")


def run_root(text: str | Path) -> Path:
    """A run root as a path; TrialError (one line) for an object-store URI such as s3://."""
    text = str(text)
    scheme, sep, _ = text.partition("://")
    if sep:
        kind = "object storage" if scheme.lower() in _OBJECT_STORES else "a URL"
        raise TrialError(
            f"{text}: a run root on {kind} ({scheme}://) is not supported; use a folder that "
            f"every worker mounts at the same path, e.g. NFS (docs/sweeps.md: what "
            f"{scheme}:// would take)"
        )
    # Absolute, so that a worker started elsewhere (a `ray start` node) finds the same folder.
    return Path(text).absolute()


def executor_for(workers: int) -> Executor:
    """One worker runs inline (no process start-up); more use a local process pool."""
    return InlineExecutor() if workers == 1 else LocalProcessPool(workers)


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
    from analyze.ray_executor import RayExecutor, RayUnavailable, ray_module

    if not args.cpus_per_task > 0:
        raise TrialError(f"--cpus-per-task must be > 0, got {args.cpus_per_task}")
    try:
        ray_module()
    except RayUnavailable as exc:
        raise TrialError(str(exc)) from None
    if args.address is not None:
        return RayExecutor(address=args.address, cpus_per_task=args.cpus_per_task)
    return RayExecutor(num_cpus=args.workers, cpus_per_task=args.cpus_per_task)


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
    steps: int | Mapping[str, int],
    actions: tuple[str, ...],
    root_seed: int,
    runs_root: Path,
    prefix: str = "trial",
) -> list[TrialSpec]:
    """Every (trial, policy) run, trial-major; trial k's seed is the k-th child of the root.

    `steps` is one budget for all, or one per policy (imsl may get a larger budget than the table
    reads, so that Algorithm 1 can stop it on its own).
    """
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    seeds = spawn_seeds(root_seed, trials)
    return [
        TrialSpec(
            policy,
            actions,
            k,
            seeds[k],
            steps[policy] if isinstance(steps, Mapping) else steps,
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
    if not manifest_path(folder).exists():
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
class TrialTask:
    spec: TrialSpec
    config: CollectConfig
    mode: str  # collect | resume | overwrite, as the planner decided
    code: str = ""  # the planner's code version; a worker running other code refuses the task


def run_trial_task(task: TrialTask) -> Path:
    """Worker side: run (or resume, or reuse) one trial (imports the simulator here, in the worker).

    The mode is decided again here, from the folder as this worker finds it: a task run again
    after its worker died finds the run it had started and resumes it.
    """
    spec = task.spec
    if task.code and task.code != code_version():
        # A run records the code version that made it; one tree for every worker keeps a run
        # independent of which worker made it (and lets any worker resume it).
        raise TrialError(
            f"{spec.run_dir}: this worker runs code {code_version()}, the planner "
            f"{task.code}; install the same tree on every node"
        )
    mode = _redecide(task)
    if mode == "reuse":
        return spec.run_dir
    from collect.collector import RunRequest, collect_run
    from collect.logbook import RunError

    request = RunRequest(
        out=spec.run_dir,
        steps=spec.steps,
        seed=spec.seed,
        policy=spec.policy,
        actions=spec.actions,
        config=task.config,
        recording=False,
        resume=mode == "resume",
        force=mode == "overwrite",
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


def _redecide(task: TrialTask) -> str:
    """The mode for the folder as it is now; the planned one where nothing has happened yet."""
    try:
        return decide(task.spec, task.config)
    except TrialError:
        if task.mode == "overwrite":  # the clash the planner was told to overwrite
            return "overwrite"
        raise


def collect_trial(spec: TrialSpec, config: CollectConfig, mode: str) -> Path:
    """Collect one trial in this process, `mode` as `decide` returned it (not 'reuse')."""
    return run_trial_task(TrialTask(spec, config, mode, code_version()))


def run_trials(
    policies: Sequence[str],
    trials: int,
    steps: int | Mapping[str, int],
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
    code = code_version()
    tasks = [
        TrialTask(s, config, m, code) for s, m in zip(specs, modes, strict=True) if m != "reuse"
    ]
    bar = tqdm(
        total=len(specs),
        initial=len(specs) - len(tasks),
        unit="trial",
        desc=f"trials {action_set_name(actions)}",
        disable=not progress,
        dynamic_ncols=True,
    )
    try:
        for _ in executor.map(run_trial_task, tasks):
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
    add_executor_options(parser)
    parser.add_argument(
        "--runs",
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
