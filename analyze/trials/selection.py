"""Run selection for the tables and figures: which runs, checked against each other and the truth.

Explicit run folders (the `RUN_DIR` positionals) or planned trials give `RunInfo`s; these check
that they share one action set and that the ground truth was built for it, and trace them grouped
by policy.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Protocol

from analyze.paper.stats import TableError
from analyze.scores.error_trace import RunInfo, RunTrace, TraceError, read_run_info, trace_run
from analyze.scores.forward_model import grasp_queries, orbit_queries
from analyze.trials.plan import action_set_name
from analyze.truth import offline_world
from analyze.truth.ground_truth import TruthError, read_truth


class TruthLike(Protocol):
    """What the table needs of ground truth (analyze.truth.ground_truth.Truth has it)."""

    # Read-only members, so the frozen Truth dataclass (and its dict) fit.
    @property
    def orbit(self) -> Mapping[tuple[str, str], float]: ...
    @property
    def actions(self) -> tuple[str, ...]: ...


def check_action_sets(infos: Sequence[RunInfo]) -> tuple[str, ...]:
    """The one action set of all `infos`; TableError naming a run of each set if they mix."""
    sets: dict[tuple[str, ...], str] = {}
    for info in infos:
        sets.setdefault(info.actions, info.run_id)
    if len(sets) > 1:
        shown = "; ".join(f"{action_set_name(a)} (e.g. {r})" for a, r in sets.items())
        raise TableError(f"runs mix action sets: {shown}; a table compares one action set")
    if not sets:
        raise TableError("no runs")
    return next(iter(sets))


def check_truth(truth: TruthLike, actions: Sequence[str]) -> None:
    """Ground truth must have been built with (at least) the runs' actions and have edges."""
    missing = [a for a in actions if a not in truth.actions]
    if missing:
        raise TableError(
            f"ground truth was built for {action_set_name(truth.actions)}, the runs "
            f"use {action_set_name(actions)}; rebuild it with python -m analyze "
            f"ground-truth --actions {action_set_name(actions)}"
        )
    if not truth.orbit:
        raise TableError("ground truth has no ORBIT edges")


def read_truth_checked(path: Path, actions: Sequence[str]) -> TruthLike:
    """Ground truth from `path`, checked against the action set; TableError if unusable."""
    try:
        truth = read_truth(path)
    except TruthError as exc:
        raise TableError(" ".join(str(exc).split())) from exc
    check_truth(truth, actions)
    return truth


def forward_queries(path: Path, actions: Sequence[str]) -> list:
    """Held-out ground-truth queries for the forward-model measure; none if the ground truth
    folder lacks the aspect map (older builds)."""
    try:
        data = offline_world.load(path)
    except TruthError:
        return []
    queries = [orbit_queries(data)]
    grasp = grasp_queries(data) if "GRASP" in actions else None
    return queries + ([grasp] if grasp is not None else [])


def explicit_runs(run_dirs: Sequence[Path]) -> list[RunInfo]:
    infos = []
    for run_dir in run_dirs:
        try:
            info = read_run_info(run_dir)
        except TraceError as exc:
            raise TableError(str(exc)) from exc
        if info.status != "complete":
            raise TableError(f"{run_dir}: run is {info.status}, not complete")
        infos.append(info)
    return infos


def trace_by_policy(
    infos: Sequence[RunInfo],
    truth: TruthLike | None,
    snapshot_at: Sequence[int] = (),
    forward: Sequence = (),
    orbit_error: bool = True,
) -> dict[str, list[RunTrace]]:
    """Trace every run (in the given order), grouped by policy; `forward` are held-out queries
    (analyze.scores.forward_model) to score the learned forward model on. Without `orbit_error`
    the truth gives only the true transitions found (`all_truth_found`), not the model error."""
    grouped: dict[str, list[RunTrace]] = {}
    orbit = truth.orbit if truth is not None and orbit_error else None
    edges = getattr(truth, "edges", None)
    truth_edges = (
        {(r["aspect_from"], r["action"], r["aspect_to"]) for r in edges.to_pylist()}
        if edges is not None
        else None
    )
    for info in infos:
        try:
            _, trace = trace_run(info.path, orbit, snapshot_at, forward, truth_edges)
        except TraceError as exc:
            raise TableError(str(exc)) from exc
        if not trace.reproduces_log:
            print(
                f"warning: {info.run_id}: replay does not reproduce the logged reward/value "
                f"(collected by other learner code?); the table uses the replay",
                file=sys.stderr,
            )
        grouped.setdefault(info.policy, []).append(trace)
    return grouped
