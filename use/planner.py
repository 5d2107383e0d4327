"""The learned ATG as an MDP over aspects, planned by finite-horizon value iteration. Pure logic.

States are the library's vocabulary (the model's aspects and UNKNOWN), actions a fixed candidate
set of (action, rho): identification's grid (use.episode.candidates), a PLACE grid with LIFT and
PLACE, and the mean of every learned edge, each offered where the world offers it (`offered`):
ORBIT and GRASP with the hands empty, RELEASE and LIFT while holding, PLACE while lifted. The
transition p(s' | s, a, rho) is identification's (use.belief.transition: learn.forward's posterior
predictive with its floor). With P_0(s) = [goal(s)],

    Q_k(s, c) = sum_s' p(s' | s, c) P_{k-1}(s'),
    P_k(s) = 1 if goal(s), else Q_k(s, c_k(s)),

P_k(s) is the probability of perceiving the goal within k actions from s under the plan; c_k(s)
maximises Q_k(s, .) and, among candidates whose Q_k is within `tolerance` of the best, the
discounted value V_k (the same backup with V_k(s) = discount * sum_s' p V_{k-1}), so that of two
plans as likely to succeed the sooner one wins. docs/planning.md has the formulation.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass, field

import numpy as np

from learn import available_actions
from learn.forward import ModelEdge
from use.belief import BeliefConfig, Library, first_best, transition
from use.goals import Goal, parse_aspect

Candidate = tuple[str, tuple[float, ...]]
EVERY_ACTION = ("ORBIT", "GRASP", "LIFT", "PLACE")  # RELEASE comes with GRASP


@dataclass(frozen=True)
class PlannerConfig:
    # The tie-break between plans whose success probabilities are within `tolerance`: the one
    # with the larger expected discount**actions, i.e. the sooner.
    discount: float = 0.9
    tolerance: float = 1e-3
    belief: BeliefConfig = field(default_factory=BeliefConfig)

    def __post_init__(self) -> None:
        if not 0.0 < self.discount <= 1.0:
            raise ValueError(f"discount must be in (0, 1], got {self.discount!r}")
        if not 0.0 <= self.tolerance < 1.0:
            raise ValueError(f"tolerance must be in [0, 1), got {self.tolerance!r}")


@dataclass(frozen=True)
class Decision:
    index: int  # into the planner's candidates
    action: str
    rho: tuple[float, ...]
    success: float  # P_k at the current aspect under the plan
    value: float  # the discounted tie-break value V_k


@dataclass(frozen=True)
class PlanStep:
    """One step of the plan as the planner expects it to unfold (Planner.path)."""

    aspect: str  # the state the step acts from
    action: str
    rho: tuple[float, ...]
    successor: str  # its most likely outcome
    success: float  # P_k from `aspect` with the step's k actions left


def edge_means(edges: Sequence[ModelEdge], actions: Collection[str]) -> list[Candidate]:
    """The means of the learned edges of `actions`, each once, in the edges' order."""
    out: list[Candidate] = []
    for e in edges:
        c = (e.action, tuple(float(v) for v in e.mu))
        if e.action in actions and e.mu and c not in out:
            out.append(c)
    return out


def offered(action: str, grasping: bool, lifted: bool) -> bool:
    """Whether the world offers `action` in this state of the hands (learn.available_actions)."""
    return action in available_actions(EVERY_ACTION, grasping, lifted)


def with_release(cands: Sequence[Candidate]) -> list[Candidate]:
    """The candidates, ORBIT's first, then GRASP's, then RELEASE (when GRASP is among them), then
    LIFT's and PLACE's (when given)."""
    order = {"ORBIT": 0, "GRASP": 1, "LIFT": 3, "PLACE": 4}
    out = sorted((c for c in cands if c[0] in order), key=lambda c: order[c[0]])
    if any(a == "GRASP" for a, _ in out):
        grasps = sum(a in ("ORBIT", "GRASP") for a, _ in out)
        out.insert(grasps, ("RELEASE", ()))
    return out


class Planner:
    """Value iteration over one object's learned ATG towards one goal (module docstring)."""

    def __init__(
        self,
        lib: Library,
        goal: Goal,
        cands: Sequence[Candidate],
        horizon: int,
        cfg: PlannerConfig | None = None,
        obj: int = 0,
    ) -> None:
        self.lib, self.goal, self.cfg = lib, goal, cfg or PlannerConfig()
        self.cands = list(cands)
        if horizon < 1 or not self.cands:
            raise ValueError("a planner needs a horizon >= 1 and at least one candidate")
        self.states = lib.vocab
        self.goal_mask = np.array([goal.holds(s) for s in self.states])
        parsed = [parse_aspect(s) for s in self.states]
        # allowed[c, s]: what the world offers in the hands' state aspect s shows.
        self.allowed = np.array(
            [
                [offered(a, p is not None and p.held, p is not None and p.lifted) for p in parsed]
                for a, _ in self.cands
            ]
        )
        b = self.cfg.belief
        self.t = np.stack([transition(lib, obj, a, rho, b) for a, rho in self.cands])
        self.p = [self.goal_mask.astype(float)]  # P_k per k
        self.v = [self.goal_mask.astype(float)]  # V_k per k
        self.choice: list[np.ndarray] = [np.full(len(self.states), -1)]
        for _ in range(horizon):
            self._backup()

    @property
    def reachable(self) -> bool:
        """Some aspect of the model satisfies the goal."""
        return bool(self.goal_mask.any())

    def _backup(self) -> None:
        qp = self.t @ self.p[-1]  # (C, S)
        qv = self.t @ self.v[-1]
        c = _choose(qp, qv, self.allowed, self.cfg.tolerance)
        cols = np.arange(len(self.states))
        stuck = ~self.allowed.any(axis=0)  # e.g. a held aspect without RELEASE among the candidates
        p = np.where(self.goal_mask, 1.0, np.where(stuck, 0.0, qp[c, cols]))
        v = np.where(self.goal_mask, 1.0, np.where(stuck, 0.0, self.cfg.discount * qv[c, cols]))
        self.p.append(p)
        self.v.append(v)
        self.choice.append(c)

    def success(self, aspect: str, remaining: int) -> float:
        """P_k of the plan from `aspect` with k = `remaining` actions left."""
        return float(self.p[min(remaining, len(self.p) - 1)][self.lib.index(aspect)])

    def decide(
        self,
        aspect: str,
        remaining: int,
        grasping: bool,
        exclude: Collection[int] = (),
        lifted: bool = False,
    ) -> Decision:
        """The best candidate from the perceived `aspect` with `remaining` actions left among
        those the hands' state offers (`grasping`, `lifted`: `offered`), none in `exclude`
        (unless that leaves nothing)."""
        nxt = self.t[:, self.lib.index(aspect), :]
        return self.decide_from(nxt, remaining, grasping, exclude, lifted)

    def decide_from(
        self,
        nxt: np.ndarray,
        remaining: int,
        grasping: bool,
        exclude: Collection[int] = (),
        lifted: bool = False,
    ) -> Decision:
        """As `decide`, with the next aspect's distribution after each candidate given
        (`nxt[c, s']`, e.g. from the bearing filter) in place of the aspect's row of the MDP."""
        if remaining < 1:
            raise ValueError("no action left to plan")
        k = min(remaining, len(self.p) - 1)
        qp, qv = nxt @ self.p[k - 1], nxt @ self.v[k - 1]
        ok = np.array([offered(a, grasping, lifted) for a, _ in self.cands])
        fresh = ok.copy()
        fresh[list(exclude)] = False
        ok = fresh if fresh.any() else ok
        c = int(_choose(qp[:, None], qv[:, None], ok[:, None], self.cfg.tolerance)[0])
        action, rho = self.cands[c]
        return Decision(c, action, rho, float(qp[c]), float(self.cfg.discount * qv[c]))

    def path(
        self, aspect: str, remaining: int, first: Decision, first_next: np.ndarray
    ) -> list[PlanStep]:
        """The plan from `aspect` with `remaining` actions left: `first` (the decision taken, whose
        next-aspect distribution is `first_next`), then the policy's choice c_k(s) from each most
        likely successor, until the goal, a state without an action, a state already on the path
        or the end of the budget."""
        s = self.lib.index(aspect)
        c, nxt, success = first.index, first_next, first.success
        seen, out = {s}, []
        for k in range(remaining, 0, -1):
            if k < remaining:
                if self.goal_mask[s] or not self.allowed[:, s].any():
                    break
                c = int(self.choice[min(k, len(self.choice) - 1)][s])
                nxt, success = self.t[c, s], float(self.p[min(k, len(self.p) - 1)][s])
            after = int(np.argmax(nxt))  # the first of equally likely outcomes
            action, rho = self.cands[c]
            out.append(PlanStep(self.states[s], action, rho, self.states[after], success))
            if after in seen:
                break
            seen.add(after)
            s = after
        return out


def _choose(qp: np.ndarray, qv: np.ndarray, allowed: np.ndarray, tol: float) -> np.ndarray:
    """Per column, the allowed row with the largest qp, or the largest qv among the rows within
    `tol` of it (the first of exact ties: use.belief.first_best)."""
    qp = np.where(allowed, qp, -np.inf)
    best = qp.max(axis=0)
    near = allowed & (qp >= best - tol)
    out = np.empty(qp.shape[1], dtype=int)
    for s in range(qp.shape[1]):
        if not allowed[:, s].any():  # no action from here: nothing to choose
            out[s] = 0
            continue
        scores = np.where(near[:, s], qv[:, s], -np.inf)
        out[s] = first_best(scores.tolist())
    return out
