"""Action selection: the imsl policy (its "plan" and "coverage" rules) and the random baseline.

Policies read the model (graph and values) and never write it; all their randomness comes from
one Generator plus the coverage streams, consumed only inside `select`, so the same seed and the
same select/update calls give the same selections (the collector rebuilds policy state on
--resume from that). Neither rule refines an edge: every rho is a coverage point, and `plan` lets
the forward model and the values choose which point of the current batch to spend next, and on
which action type, a parameterless type (RELEASE and LIFT while grasping) by the same sum over
its outcomes weighted by their counts. With PLACE in the action set the value waiting at an
outcome is its travel value through the whole graph (learn/_travel.py); otherwise it is the
outcome's best edge (docs/learner.md, *Action selection*, *Lift and place*).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from atglab.schemas import SELECTIONS
from learn import _config
from learn._actions import PLACE, is_grasping
from learn._config import DISCOVERY_BATCH, GRASP_TRIES, LOOKAHEAD, LearnerConfig
from learn._coverage import Coverage
from learn._forward import log_density, out_edges
from learn._model import Model
from learn._travel import GAMMA, V_MAX, travel_values

UNKNOWN_COUNT = 1.0  # pseudo-count of the unknown outcome, spread uniformly over the box
GRASP_STREAK = 2  # GRASPs in a row from one pose before a grasp without success moves on


@dataclass(frozen=True)
class Selection:
    """The chosen action, its parameters and how it was chosen (`coverage`/`refine`/`random`)."""

    action: str
    rho: np.ndarray
    selection: str

    def __post_init__(self) -> None:
        if self.selection not in SELECTIONS:
            raise ValueError(f"selection must be one of {SELECTIONS}, got {self.selection!r}")


class ImslPolicy:
    def __init__(
        self,
        config: LearnerConfig,
        model: Model,
        rng: np.random.Generator,
        seed: int,
        actions: tuple[str, ...],
    ):
        self._config = config
        self._actions = actions
        # With PLACE the value waiting at an outcome is its travel value through the whole
        # graph (learn/_travel.py); without it the robot never leaves one resting orientation
        # and the one-step look-ahead is the measured default.
        self._deep = PLACE in actions
        self._travel: dict[str, float] = {}
        self._model = model
        self._rng = rng
        self._coverage = Coverage(
            seed,
            model.spaces,
            config.lhs_batch,
            config.coverage,
            config.late_batch,
            _config.LATE_AFTER,
            {"ORBIT": config.orbit_batch} if config.orbit_batch else None,
        )
        # "plan": GRASPs selected in a row at the current aspect (a failed GRASP leaves the robot
        # where it was, so these all start from the same pose). Moves only inside select.
        self._last_aspect: str | None = None
        self._streak = 0

    def select(self, aspect: str, available: tuple[str, ...]) -> Selection:
        if self._config.rule == "plan":
            return self._plan(aspect, available)
        return self._cover(aspect, available)

    def _cover(self, aspect: str, available: tuple[str, ...]) -> Selection:
        action = available[int(self._rng.integers(len(available)))]
        return Selection(action, self._coverage.next(aspect, action), "coverage")

    def _plan(self, aspect: str, available: tuple[str, ...]) -> Selection:
        if aspect != self._last_aspect:
            self._last_aspect, self._streak = aspect, 0
        if len(available) == 1 and self._model.spaces[available[0]].dim == 0:
            return Selection(available[0], np.empty(0), "coverage")  # RELEASE alone: no choice
        if self._deep:
            model = self._model
            self._travel = travel_values(model.atg, model.q.f, self._actions, UNKNOWN_COUNT)
        best: tuple[float, str, int] | None = None
        for action in available:
            if self._model.spaces[action].dim == 0:  # RELEASE or LIFT: only the type to choose
                index, score = 0, self._type_score(aspect, action)
            else:
                index, score = self._best_point(aspect, action)
            if best is None or score > best[0]:
                best = (score, action, index)
        assert best is not None  # `available` is never empty
        _, action, index = best
        self._streak = self._streak + 1 if action == "GRASP" else 0
        if self._model.spaces[action].dim == 0:
            return Selection(action, np.empty(0), "coverage")
        return Selection(action, self._coverage.take(aspect, action, index), "coverage")

    def _type_score(self, aspect: str, action: str) -> float:
        """A parameterless action's score (LIFT or RELEASE while grasping, lift runs only), as a
        point's: its outcomes weighted by their counts, the unknown outcome by UNKNOWN_COUNT
        (the top if never tried here), each worth its f plus the travel value waiting there."""
        edges = out_edges(self._model.atg, aspect, action)
        if not edges:
            return self._top()
        f = self._model.q.f
        counts = np.array([*(float(e.n) for e in edges), UNKNOWN_COUNT])
        values = [
            f.get((aspect, action, e.target), 0.0)
            + (GAMMA * self._travel[e.target] if e.target != aspect else 0.0)
            for e in edges
        ]
        return float(np.array([*values, self._unknown()]) @ (counts / counts.sum()))

    def _top(self) -> float:
        """The score no point can beat: a type or an outcome never seen here."""
        return V_MAX if self._deep else 1.0 + LOOKAHEAD

    def _unknown(self) -> float:
        """What the unknown outcome is worth: an edge's top f, or R-max's V_MAX with travel."""
        return V_MAX if self._deep else 1.0

    def _best_point(self, aspect: str, action: str) -> tuple[int, float]:
        """The index of the best remaining coverage point of (aspect, action) and its score."""
        model, atg = self._model, self._model.atg
        edges = out_edges(atg, aspect, action)
        # An ORBIT keeps the resting orientation: it may reach that orientation's aspects only.
        discovering = action == "ORBIT" and len(edges) < atg.orientation_visual(aspect)
        if discovering and self._config.coverage == "sobol":
            # Several points of the unexplored stratum may come next, the block kept whole.
            self._coverage.extend(aspect, action, DISCOVERY_BATCH)
        candidates = self._coverage.remaining(aspect, action)
        top = self._top()  # no point can score more
        if not edges:
            return 0, top  # never tried here: every outcome is unknown
        space = model.spaces[action]
        prior = space.prior_cov(self._config.prior_width)
        logs = [math.log(e.n) + log_density(e, candidates, space, prior) for e in edges]
        logs.append(np.full(len(candidates), math.log(UNKNOWN_COUNT / float(np.prod(space.width)))))
        weights = np.array(logs)
        weights = np.exp(weights - weights.max(axis=0))
        weights /= weights.sum(axis=0)  # (edges + 1, candidates): p(s' | s, a, rho) and unknown
        if action == "GRASP":
            tries = sum(e.n for e in edges)
            trying = tries < GRASP_TRIES and self._streak < GRASP_STREAK
            if trying and not any(is_grasping(e.target) for e in edges):
                # No valid grasp here yet: keep trying, a few from each pose the robot comes to.
                return self._likeliest_grasp(aspect, candidates, space, prior), top
            if trying and not any(e.target == aspect for e in edges):
                # Held, but never failed here: the failure (a self-loop) is an outcome too, and
                # its value competes badly (it travels nowhere), so look for it in the least
                # explored stratum, as ORBIT does for its missing edges.
                return int(np.argmax(weights[-1])), top
        f = model.q.f
        look, waiting = (GAMMA, self._travel.__getitem__) if self._deep else (LOOKAHEAD, self._v)
        # A self-loop travels nowhere: only another aspect adds the value waiting there.
        values = [
            f.get((aspect, action, e.target), 0.0)
            + (look * waiting(e.target) if e.target != aspect else 0.0)
            for e in edges
        ]
        scores = np.array([*values, self._unknown()]) @ weights
        if discovering:
            i = int(np.argmax(weights[-1]))  # discovering: the least explored stratum
        else:
            i = int(np.argmax(scores))
        return i, float(scores[i])

    def _likeliest_grasp(self, aspect, candidates, space, prior) -> int:
        """The candidate most likely to hold, judged by the GRASPs from every other aspect:
        success edges (into a grasp aspect) against failures, each by count x density."""
        atg = self._model.atg
        succeed = np.zeros(len(candidates))
        total = np.full(len(candidates), UNKNOWN_COUNT / float(np.prod(space.width)))
        for other in atg.nodes:
            if other == aspect or is_grasping(other):
                continue
            for e in out_edges(atg, other, "GRASP"):
                w = e.n * np.exp(log_density(e, candidates, space, prior))
                total += w
                if is_grasping(e.target):
                    succeed += w
        return int(np.argmax(succeed / total))

    def _v(self, aspect: str) -> float:
        """The highest value out of `aspect` (1 if never acted from: all still to learn)."""
        atg = self._model.atg
        if not atg.out.get(aspect):
            return 1.0
        _, value = self._model.q.best(atg.out.get(aspect, ()))
        return value


class RandomPolicy:
    """Baseline: uniform action type, uniform rho in the box; the model memorises the outcomes."""

    def __init__(
        self,
        config: LearnerConfig,
        model: Model,
        rng: np.random.Generator,
        seed: int,
        actions: tuple[str, ...],
    ):
        self._model = model
        self._rng = rng

    def select(self, aspect: str, available: tuple[str, ...]) -> Selection:
        action = available[int(self._rng.integers(len(available)))]
        space = self._model.spaces[action]
        rho = space.project(space.from_unit(self._rng.random(space.dim)))
        return Selection(action, rho, "random")


POLICIES: dict[str, type[ImslPolicy] | type[RandomPolicy]] = dict(
    zip(_config.POLICIES, (ImslPolicy, RandomPolicy), strict=True)
)
