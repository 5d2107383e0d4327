"""Many runs' scores as one table per policy: `python -m analyze score RUN... --summary FILE`.

At each checkpoint (the runs' shared `--every` grid): the true transitions found, mean (min-max)
over each policy's runs (those of mass >= 1 % when scored against the lift truth, else every
true transition), and each policy's mean ORBIT model error; docs/learner.md's ten-trial table of
*Lift and place* is this table over its runs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from analyze.paper.stats import BASELINE, PROPOSED
from analyze.scores.run_score import RunScore
from atglab.errors import AtgError


class SummaryError(AtgError, ValueError):
    """The scored runs cannot share one table; the message is one line."""


@dataclass(frozen=True)
class Found:
    mean: float
    low: int
    high: int


@dataclass(frozen=True)
class Summary:
    truth_dir: str
    truth_total: int  # the transitions counted: the truth's heavy ones, or all of them
    heavy: float | None  # the mass threshold when scored against the lift truth
    truth_orbit_edges: int
    policies: tuple[str, ...]
    runs: dict[str, int]  # policy -> runs
    checkpoints: tuple[int, ...]
    found: dict[str, tuple[Found, ...]]  # policy -> at each checkpoint
    error: dict[str, tuple[float, ...]]  # policy -> mean ORBIT model error at each checkpoint


def _counts(score: RunScore) -> list[int]:
    if score.lift is not None:
        return list(score.lift.heavy_found)
    return [c.found for c in score.checkpoints]


def _at(score: RunScore, points: Sequence[int]) -> tuple[list[int], list[float]]:
    """A run's found counts and errors at `points`; a run Algorithm 1 stopped keeps its last."""
    mine = [c.actions for c in score.checkpoints]
    counts, errors = _counts(score), [c.model_error for c in score.checkpoints]
    found, error = [], []
    for k in points:
        if k in mine:
            i = mine.index(k)
        elif k > score.steps and score.stop_step is not None:
            i = len(mine) - 1
        else:
            raise SummaryError(
                f"--summary: run {score.run_id} has no checkpoint at {k} actions ({score.steps} "
                "actions, not stopped by Algorithm 1); summarise runs of one budget and --every"
            )
        found.append(counts[i])
        error.append(errors[i])
    return found, error


def _order(policies: set[str]) -> tuple[str, ...]:
    first = [p for p in (PROPOSED, BASELINE) if p in policies]
    return tuple(first + sorted(policies - set(first)))


def summarise(scores: Sequence[RunScore]) -> Summary:
    """The table over `scores`, all against one truth; SummaryError if they cannot share it."""
    if not scores:
        raise SummaryError("--summary: no runs")
    truths = sorted({s.truth_dir for s in scores})
    if len(truths) > 1:
        raise SummaryError(f"--summary: the runs were scored against {', '.join(truths)}")
    longest = max(scores, key=lambda s: s.steps)
    points = tuple(c.actions for c in longest.checkpoints)
    policies = _order({s.policy for s in scores})
    found: dict[str, tuple[Found, ...]] = {}
    error: dict[str, tuple[float, ...]] = {}
    for policy in policies:
        mine = [_at(s, points) for s in scores if s.policy == policy]
        columns = list(zip(*(m[0] for m in mine), strict=True))
        found[policy] = tuple(Found(sum(c) / len(c), min(c), max(c)) for c in columns)
        errs = list(zip(*(m[1] for m in mine), strict=True))
        error[policy] = tuple(sum(e) / len(e) for e in errs)
    lift = longest.lift
    return Summary(
        truth_dir=longest.truth_dir,
        truth_total=lift.heavy_edges if lift is not None else longest.truth_edges,
        heavy=lift.mass_min if lift is not None else None,
        truth_orbit_edges=longest.truth_orbit_edges,
        policies=policies,
        runs={p: sum(s.policy == p for s in scores) for p in policies},
        checkpoints=points,
        found=found,
        error=error,
    )


def summary_markdown(summary: Summary) -> str:
    """A caption and the table: actions, found per policy, ORBIT error per policy."""
    what = (
        f"Transitions of mass >= {100 * summary.heavy:g} % found"
        if summary.heavy is not None
        else "True transitions found"
    )
    runs = " and ".join(f"{summary.runs[p]} {p}" for p in summary.policies)
    lines = [
        f"{what}, of {summary.truth_total} (ground truth {summary.truth_dir}), mean (min-max) "
        f"over {runs} runs; ORBIT error: the mean model error over the truth's "
        f"{summary.truth_orbit_edges} ORBIT edges.",
        "",
        "| actions | "
        + " | ".join(summary.policies)
        + " | "
        + " | ".join(f"{p} ORBIT error (rad)" for p in summary.policies)
        + " |",
        "| ---: |" + " --- |" * len(summary.policies) + " ---: |" * len(summary.policies),
    ]
    for i, k in enumerate(summary.checkpoints):
        found = [summary.found[p][i] for p in summary.policies]
        cells = [f"{f.mean:.1f} ({f.low}-{f.high})" for f in found]
        cells += [f"{summary.error[p][i]:.3f}" for p in summary.policies]
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
