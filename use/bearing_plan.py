"""Planning a GRASP goal over the robot's bearing: where to stand, then which rho. Pure logic.

For a goal only a grasp reaches (no view satisfies it), the hands-empty states are the ring's
bearing cells j, not the aspects: ORBIT(theta) moves j by its execution kernel, GRASP(rho) ends
in s' with p(s' | j, rho) (use.grasp_bearing); a held s' that is not the goal is RELEASEd,
back at j, and a failed GRASP leaves the robot where it stood, where its outcome would repeat,
so it is worth the best ORBIT from j:

    QO_k(j, theta) = sum_j' K_theta(j, j') W_{k-1}(j'),      F_k(j) = max_theta QO_k(j, theta),
    QG_k(j, rho) = sum_s' p(s' | j, rho) ([goal s'] + [held s', not goal] W_{k-2}(j)
                                          + [not held s'] F_{k-1}(j)),
    W_k(j) = max_c Q_k(j, c),  W_0 = F_0 = W_{-1} = 0.

ORBITs shorter than MIN_TURN are left out: ORBIT(0) moves nothing, and from where it leaves the
robot the value above would draw the failed GRASP's outcome afresh.

The choice from the bearing filter b(j) is the candidate maximising sum_j b(j) Q_k(j, c) (the
bearing taken as known after this action), with the aspect planner's tie-break: among
candidates within `tolerance` of the best, the larger discounted value, the same backup with
every action's value times `discount` (docs/planning.md, *GRASP given the bearing*).

Where GRASPs failed in the episode (failed(j), a count per cell), the backup runs with every
GRASP's hold odds at j scaled by c / (c + failed(j)) and the rest a failure: p(s' | j, rho)
takes each grasp as a fresh draw, where from one place a grasp that failed tends to fail again.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence

import numpy as np

from learn.ring import Ring
from use.belief import Library
from use.goals import Goal, parse_aspect
from use.grasp_bearing import BearingGrasp
from use.planner import Candidate, Decision, Planner, PlannerConfig, _choose
from use.ring_belief import RingLibrary

MIN_TURN = math.radians(5.0)  # rad: the shortest ORBIT the bearing plan considers
# c: one failure at a place halves the hold odds there (chosen, not fitted; measured on episode
# seeds 2 and 3 in docs/planning.md, *GRASP given the bearing*)
FAILED_PLACE_PRIOR = 1.0


class BearingPlanner(Planner):
    """The aspect planner (for held aspects and the outcome distributions) plus the bearing
    recursion for the hands-empty states (module docstring)."""

    def __init__(
        self,
        lib: Library,
        goal: Goal,
        cands: Sequence[Candidate],
        horizon: int,
        rings: RingLibrary,
        grasp: BearingGrasp,
        cfg: PlannerConfig | None = None,
    ) -> None:
        super().__init__(lib, goal, cands, horizon, cfg)
        ring = rings.rings[0]
        assert isinstance(ring, Ring)
        held = np.array([(p := parse_aspect(s)) is not None and p.held for s in self.states])
        self.orbits = [
            i for i, (a, r) in enumerate(self.cands) if a == "ORBIT" and abs(r[0]) >= MIN_TURN
        ]
        self.grasps = [i for i, (a, _) in enumerate(self.cands) if a == "GRASP"]
        kf = np.array([rings.kernel_fft("ORBIT", self.cands[i][1]) for i in self.orbits])
        self._kconj = np.conj(kf)  # correlation: the value at where each cell lands
        self._pg = np.array([grasp.outcomes(self.cands[i][1]) for i in self.grasps])
        self._goal = self.goal_mask.astype(float)
        self._pgoal = self._pg @ self._goal  # (GRASPs, cells): the chance to hold the goal
        self._pheld = self._pg @ (held & ~self.goal_mask).astype(float)  # (GRASPs, cells)
        self._pstay = self._pg @ (~held & ~self.goal_mask).astype(float)
        self.cells = rings.cells
        # A place is as wide as the grasp model shares outcomes over: its bearing kernel, with
        # its peak 1, so a failure where the robot surely stood counts one there.
        d = np.minimum(np.arange(self.cells), self.cells - np.arange(self.cells))
        place = np.exp(-0.5 * (d * (2 * math.pi / self.cells) / grasp.kernel.bearing_std) ** 2)
        self._place = np.fft.fft(place)
        self.q = self._bearing_backup(self._pgoal, self._pheld, self._pstay, horizon)

    def _bearing_backup(
        self, pgoal: np.ndarray, pheld: np.ndarray, pstay: np.ndarray, horizon: int
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Q_k for k = 0..horizon (P and V parts) from each GRASP's chance per cell to reach the
        goal, to hold elsewhere and to leave the view as it was (module docstring)."""
        cells = self.cells
        zero = [np.zeros(cells), np.zeros(cells)]
        w, w2, f = zero, zero, zero  # W_{k-1}, W_{k-2}, F_{k-1}: P and V parts
        q: list[tuple[np.ndarray, np.ndarray]] = [(np.zeros(0), np.zeros(0))]
        cols = np.arange(cells)
        no = len(self.orbits)
        for _ in range(horizon):
            qp, qv = self._q(w, w2, f, pgoal, pheld, pstay)
            c = _choose(qp, qv, np.ones_like(qp, dtype=bool), self.cfg.tolerance)
            w2, w = w, [qp[c, cols], qv[c, cols]]
            co = _choose(qp[:no], qv[:no], np.ones((no, cells), bool), self.cfg.tolerance)
            f = [qp[co, cols], qv[co, cols]]
            q.append((qp, qv))
        return q

    def _q(
        self,
        w: list[np.ndarray],
        w2: list[np.ndarray],
        f: list[np.ndarray],
        pgoal: np.ndarray,
        pheld: np.ndarray,
        pstay: np.ndarray,
    ) -> tuple:
        """(Q_k P part, V part) per (ORBIT candidates then GRASP candidates, cell), from
        W_{k-1}, W_{k-2} and F_{k-1}."""
        out = []
        gamma = self.cfg.discount
        for part in (0, 1):
            qo = np.real(np.fft.ifft(np.fft.fft(w[part])[None, :] * self._kconj, axis=1))
            # The RELEASE after a wrong hold costs an action: its V is discounted once more.
            released = w2[part] if part == 0 else gamma * w2[part]
            qg = pgoal + pheld * released[None, :] + pstay * f[part][None, :]
            q = np.vstack([qo, qg])
            out.append(q if part == 0 else gamma * q)
        return out[0], out[1]

    def decide_bearing(
        self,
        belief: np.ndarray,
        remaining: int,
        exclude: Collection[int] = (),
        failed: np.ndarray | None = None,
    ) -> Decision:
        """The best ORBIT or GRASP from the bearing filter `belief` (over the ring's cells) with
        `remaining` actions left, none in `exclude` (unless that leaves nothing). `failed[j]`:
        how many GRASPs failed from there (failed_place, summed), which scale a GRASP's hold
        odds at j by c / (c + failed[j]) in the whole plan."""
        if remaining < 1:
            raise ValueError("no action left to plan")
        k = min(remaining, len(self.q) - 1)
        qp, qv = self.q[k] if failed is None else self._failed_backup(failed, k)[k]
        rows = [*self.orbits, *self.grasps]
        bp, bv = qp @ belief, qv @ belief
        ok = np.array([r not in exclude for r in rows])
        ok = ok if ok.any() else np.ones(len(rows), bool)
        i = int(_choose(bp[:, None], bv[:, None], ok[:, None], self.cfg.tolerance)[0])
        c = rows[i]
        action, rho = self.cands[c]
        return Decision(c, action, rho, float(bp[i]), float(bv[i]))

    def failed_place(self, belief: np.ndarray) -> np.ndarray:
        """A failed GRASP's count per cell, from the bearing filter after it: where the robot
        stood (`belief`) spread over a place's width."""
        return np.clip(np.real(np.fft.ifft(np.fft.fft(belief) * self._place)), 0.0, None)

    def _failed_backup(self, failed: np.ndarray, k: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """Q up to k with every GRASP's hold odds at cell j scaled by d(j) = c / (c + failed[j])
        and the rest of its mass a failure: a grasp that failed from a place likely fails there
        again, in this plan's later steps as in its first."""
        d = (FAILED_PLACE_PRIOR / (FAILED_PLACE_PRIOR + failed))[None, :]
        lost = (1.0 - d) * (self._pgoal + self._pheld)
        return self._bearing_backup(d * self._pgoal, d * self._pheld, self._pstay + lost, k)


def view_reachable(goal: Goal, aspects: Sequence[str]) -> bool:
    """Some hands-empty aspect satisfies the goal (then the bearing GRASP plan does not apply)."""
    return any(goal.holds(a) for a in aspects if not ((p := parse_aspect(a)) and p.held))
