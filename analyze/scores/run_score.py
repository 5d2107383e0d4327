"""One run's score against a ground truth, as data: `python -m analyze score` computes it
(analyze.scores.score), the summary over runs (analyze.scores.summary) and the report
(analyze.report) read it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from analyze.scores.error_trace import EdgeKey, RunTrace
from analyze.scores.lift_score import LiftScore


@dataclass(frozen=True)
class Checkpoint:
    actions: int
    model_error: float  # rad, over the truth's ORBIT edges (pi for one not found)
    orbit_found: int  # true ORBIT edges among the learned ones
    found: int  # true transitions (every action type) the run has made
    learned: int  # edges in the learned ATG, true or not


@dataclass(frozen=True)
class RunScore:
    run_id: str
    run_dir: str
    policy: str
    seed: int
    object: str
    actions: tuple[str, ...]
    status: str
    steps: int  # actions executed (committed)
    stop_step: int | None  # Algorithm 1 stopped it after this many actions; None: it never did
    truth_dir: str
    truth_orbit_edges: int
    truth_edges: int
    checkpoints: tuple[Checkpoint, ...]
    missing: tuple[EdgeKey, ...]  # true transitions never made
    unknown: tuple[EdgeKey, ...]  # made but not in the truth (a perception slip, a rare outcome)
    trace: RunTrace | None = field(default=None, repr=False, compare=False)
    lift: LiftScore | None = None  # against the lift truth only

    def to_dict(self) -> dict:
        out = asdict(self)
        out.pop("trace")
        out.pop("lift")
        if self.lift is not None:
            out["lift"] = self.lift.to_dict()
        for key in ("missing", "unknown"):
            out[key] = [list(e) for e in out[key]]
        out["actions"] = list(self.actions)
        return out
