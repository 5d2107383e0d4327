"""Fig. 4 over the three action sets: true transitions found against actions executed.

One panel per action set (ORBIT; ORBIT+GRASP; ORBIT+GRASP+LIFT+PLACE), imsl and random as mean
+/- std bands over each set's runs, each panel over its own runs' budget (the shortest), with the
ground truth's totals dashed: the ORBIT edges, every ORBIT+GRASP transition, and the lift truth's
transitions and those of mass >= 1 %. `python -m analyze figures` draws it when its run folders
hold both policies of every set (fig4_action_sets.png); fig4_orbit_vs_grasp.png stays the
paper's figure.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from analyze.paper.stats import BASELINE, PROPOSED, TableError
from analyze.scores.error_trace import RunInfo, RunTrace
from analyze.trials.plan import action_set_name
from analyze.trials.selection import TruthLike, check_truth, trace_by_policy
from analyze.truth.cache import cache_dir
from analyze.truth.ground_truth import Truth, TruthError, read_truth
from analyze.truth.lift_truth import MASS_MIN, read_masses
from atglab.objects import DEFAULT_OBJECT
from collect.settings import ACTION_SETS

FILE = "fig4_action_sets.png"
ORBIT = ACTION_SETS["orbit"]
ORBIT_GRASP = ACTION_SETS["orbit,grasp"]
LIFT_SET = ACTION_SETS["orbit,grasp,lift,place"]
SETS = (ORBIT, ORBIT_GRASP, LIFT_SET)
POLICIES = (PROPOSED, BASELINE)
DEFAULT_LIFT_TRUTH = cache_dir(DEFAULT_OBJECT, LIFT_SET)  # where `analyze score` caches it


@dataclass(frozen=True)
class LiftTruth:
    path: Path
    truth: Truth
    heavy: int  # transitions of mass >= MASS_MIN


@dataclass(frozen=True)
class Panel:
    actions: tuple[str, ...]
    traces: Mapping[str, Sequence[RunTrace]]  # policy -> runs traced with the truth's edges
    steps: int  # the panel's x range: its shortest run's budget
    totals: tuple[tuple[str, int], ...]  # (label, count): a dashed line each


def why_not(infos: Sequence[RunInfo], truth: TruthLike, lift_dir: Path) -> str | None:
    """Why the figure cannot be drawn from `infos`, in a few words; None if it can."""
    have = {(i.policy, i.actions) for i in infos}
    missing = [f"{p} {action_set_name(a)}" for a in SETS for p in POLICIES if (p, a) not in have]
    if missing:
        return f"no runs of {', '.join(missing)} (it needs imsl and random runs of each set)"
    if "GRASP" not in truth.actions or getattr(truth, "edges", None) is None:
        return "the ground truth (--truth) has no GRASP transitions"
    if not (Path(lift_dir) / "summary.json").is_file():
        return (
            f"no lift ground truth in {lift_dir} (python -m analyze ground-truth --actions "
            f"orbit,grasp,lift,place --out {lift_dir})"
        )
    return None


def read_lift_truth(lift_dir: Path) -> LiftTruth:
    """The lift truth and its count of heavy transitions; TableError if it is unusable."""
    try:
        truth = read_truth(lift_dir)
        heavy = len(read_masses(lift_dir).heavy(MASS_MIN))
    except TruthError as exc:
        raise TableError(f"--lift-truth: {' '.join(str(exc).split())}") from exc
    check_truth(truth, LIFT_SET)
    return LiftTruth(Path(lift_dir), truth, heavy)


def panels(
    infos: Sequence[RunInfo],
    traces: Mapping[tuple[str, tuple[str, ...]], Sequence[RunTrace]],
    truth: TruthLike,
    lift: LiftTruth,
) -> list[Panel]:
    """The three panels: `traces` has the ORBIT and ORBIT+GRASP runs (traced with the truth's
    edges); the lift runs are traced here against the lift truth."""
    lifted = trace_by_policy(
        [i for i in infos if i.actions == LIFT_SET], lift.truth, orbit_error=False
    )
    edges = getattr(truth, "edges", None)
    assert edges is not None  # why_not checked it
    totals = {
        ORBIT: ((f"ground truth: {len(truth.orbit)} ORBIT edges", len(truth.orbit)),),
        ORBIT_GRASP: ((f"ground truth: {edges.num_rows} transitions", edges.num_rows),),
        LIFT_SET: (
            (f"ground truth: {lift.truth.edges.num_rows} transitions", lift.truth.edges.num_rows),
            (f"of mass >= {100 * MASS_MIN:g} %: {lift.heavy}", lift.heavy),
        ),
    }
    out = []
    for actions in SETS:
        mine = {p: lifted[p] if actions == LIFT_SET else traces[(p, actions)] for p in POLICIES}
        steps = min(i.steps for i in infos if i.actions == actions)
        out.append(Panel(actions, mine, steps, totals[actions]))
    return out
