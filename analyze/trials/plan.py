"""The trial plan: which runs a set of trials is, where they live, and what to do with each.

One root seed gives the per-trial seeds (`atglab.seeding.spawn_seeds`); trial k uses the same seed
for every policy and action set (analyze/trials/runner.py says why). Run folders are
RUNS/{prefix}-{policy}-{actions}-t{k}; `decide` says, from a folder as it is, whether its run is
reused, resumed, collected or (with force) overwritten.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from analyze.scores.error_trace import RunInfo, TraceError, read_run_info
from atglab.argtypes import non_negative_int, positive_int
from atglab.cli import option
from atglab.config_io import to_dict
from atglab.errors import AtgError
from atglab.manifest import manifest_path
from atglab.seeding import spawn_seeds
from collect.settings import ACTION_SETS, CollectConfig, action_set_text
from learn import POLICIES


@dataclass(frozen=True)
class TrialDefaults:
    """A set of trials: what `table`, `figures` and `seeds` use unless their flags say."""

    trials: int = option(5, "trials per policy", type=positive_int)
    root_seed: int = option(0, "root seed; trial k's seed is its k-th child", type=non_negative_int)
    prefix: str = option("trial", "run folder prefix: RUNS/PREFIX-POLICY-ACTIONS-tK")
    every: int = option(50, "checkpoint spacing in actions (Table I's rows)", type=positive_int)


TRIALS = TrialDefaults()


class TrialError(AtgError, ValueError):
    """A trial cannot be run or reused as asked; the message is one line."""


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


action_set_name = action_set_text  # 'orbit' or 'orbit,grasp', as `--actions` spells it


def run_name(prefix: str, policy: str, actions: Sequence[str], trial: int) -> str:
    return f"{prefix}-{policy}-{actions_slug(actions)}-t{trial}"


def plan_trials(
    policies: Sequence[str],
    trials: int,
    steps: int | Mapping[str, int],
    actions: tuple[str, ...],
    root_seed: int,
    runs_root: Path,
    prefix: str = TRIALS.prefix,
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
