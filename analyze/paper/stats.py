"""Table I's numbers: per-policy model error at the checkpoints, mean +/- std, Welch's p-value.

Pure: traced runs in (analyze.scores.error_trace), records out; analyze/paper/outputs.py writes
them.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import cast

import numpy as np
from scipy.stats import ttest_ind

from analyze.scores.error_trace import RunTrace, TraceError
from atglab.errors import AtgError

PROPOSED, BASELINE = "imsl", "random"
LABELS = {PROPOSED: "Proposed", BASELINE: "Rand+Memorize"}


class TableError(AtgError, ValueError):
    """The inputs cannot make a table; the message is one line."""


@dataclass(frozen=True, eq=False)
class PolicyErrors:
    """One policy's trials at the table's checkpoints; arrays are (trials, checkpoints)."""

    policy: str
    run_ids: tuple[str, ...]
    error: np.ndarray
    orbit_edges: np.ndarray
    truth_found: np.ndarray
    stop_steps: tuple[int | None, ...]  # Algorithm 1's stop, None if the run used its budget
    # Forward-model scores at the checkpoints (analyze.scores.forward_model), e.g. "orbit_ll":
    # (trials, checkpoints) each; empty when traced without held-out queries.
    forward: dict[str, np.ndarray] = field(default_factory=dict)
    # Model error after every action 1..budget (trials, budget), for the sample-efficiency ratio.
    curves: np.ndarray | None = None
    # At Algorithm 1's stop (or the run's last action): error, truth edges found (all action
    # types), per trial.
    stop_error: tuple[float, ...] = ()
    stop_truth_found: tuple[int, ...] = ()  # -1: traced without the full truth edge set
    all_truth_found: np.ndarray | None = None  # (trials, checkpoints), every action type

    def __post_init__(self) -> None:
        shape = (len(self.run_ids), self.error.shape[1] if self.error.ndim == 2 else -1)
        if self.error.ndim != 2 or self.error.shape[0] == 0:
            raise ValueError("PolicyErrors needs a (trials, checkpoints) error array")
        if any(a.shape != shape for a in (self.error, self.orbit_edges, self.truth_found)):
            raise ValueError("PolicyErrors arrays must be (trials, checkpoints)")
        if len(self.stop_steps) != shape[0]:
            raise ValueError("PolicyErrors needs one stop step per trial")


@dataclass(frozen=True)
class TableRow:
    actions: int  # |A|, the checkpoint
    p_value: float  # NaN when undefined (fewer than 2 trials, or no variance in either group)
    proposed_mean: float
    proposed_std: float
    baseline_mean: float
    baseline_std: float


@dataclass(frozen=True, eq=False)
class TableI:
    checkpoints: tuple[int, ...]
    action_set: tuple[str, ...]
    truth_edges: int  # ground-truth ORBIT edges the error is averaged over
    proposed: PolicyErrors
    baseline: PolicyErrors

    @property
    def rows(self) -> list[TableRow]:
        return [
            TableRow(
                k,
                welch_p(self.proposed.error[:, j], self.baseline.error[:, j]),
                *_mean_std(self.proposed.error[:, j]),
                *_mean_std(self.baseline.error[:, j]),
            )
            for j, k in enumerate(self.checkpoints)
        ]


# ---------------------------------------------------------------------- the pure part
def checkpoints_for(steps: int, every: int) -> tuple[int, ...]:
    """every, 2 every, ... up to `steps`, and `steps` itself (the budget is always a row)."""
    if steps < 1 or every < 1:
        raise ValueError("steps and every must be >= 1")
    points = list(range(every, steps + 1, every))
    if not points or points[-1] != steps:
        points.append(steps)
    return tuple(points)


def welch_p(a: np.ndarray, b: np.ndarray) -> float:
    """Welch's t-test p-value; NaN where it is undefined instead of a warning."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(a) < 2 or len(b) < 2 or (np.ptp(a) == 0 and np.ptp(b) == 0):
        return math.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(ttest_ind(a, b, equal_var=False).pvalue)


def _mean_std(x: np.ndarray) -> tuple[float, float]:
    return float(np.mean(x)), float(np.std(x, ddof=1)) if len(x) > 1 else math.nan


def policy_errors(
    policy: str, traces: Sequence[RunTrace], checkpoints: Sequence[int]
) -> PolicyErrors:
    if not traces:
        raise TableError(f"no {policy} runs")
    names = sorted(set.intersection(*(set(t.forward) for t in traces)))
    last = checkpoints[-1]
    return PolicyErrors(
        forward={
            name: np.array([t.at(name, checkpoints) for t in traces], dtype=float) for name in names
        },
        curves=np.array([t.curve("error", last) for t in traces], dtype=float),
        # Traces scored against truth (the curves above need it too): the error series exists.
        stop_error=tuple(float(cast(np.ndarray, t.error)[-1]) for t in traces),
        stop_truth_found=tuple(
            int(t.all_truth_found[-1]) if t.all_truth_found is not None else -1 for t in traces
        ),
        all_truth_found=np.array(
            [t.at("all_truth_found", checkpoints) for t in traces]
            if all(t.all_truth_found is not None for t in traces)
            else np.zeros((0, len(checkpoints))),
            dtype=float,
        ),
        policy=policy,
        run_ids=tuple(t.run_id for t in traces),
        error=np.array([t.at("error", checkpoints) for t in traces], dtype=float),
        orbit_edges=np.array([t.at("orbit_edges", checkpoints) for t in traces], dtype=float),
        truth_found=np.array([t.at("truth_found", checkpoints) for t in traces], dtype=float),
        stop_steps=tuple(t.stop_step for t in traces),
    )


def build_table(
    traces: Mapping[str, Sequence[RunTrace]],
    checkpoints: Sequence[int],
    action_set: tuple[str, ...],
    truth_edges: int,
) -> TableI:
    """Table I from traced runs grouped by policy (traced with truth)."""
    try:
        return TableI(
            tuple(checkpoints),
            action_set,
            truth_edges,
            policy_errors(PROPOSED, traces.get(PROPOSED, ()), checkpoints),
            policy_errors(BASELINE, traces.get(BASELINE, ()), checkpoints),
        )
    except TraceError as exc:
        raise TableError(str(exc)) from exc
