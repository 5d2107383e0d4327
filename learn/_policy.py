"""Action selection: the paper's imsl policy (refine or cover) and the random baseline.

Policies read the model (graph and values) and never write it. All their randomness comes from
one Generator plus the coverage streams, and is consumed only inside `select`, so the same seed
and the same sequence of select/update calls give the same selections (the collector relies on
this to rebuild policy state on --resume).

imsl at aspect s (paper, Action Selection): let e* be the highest-valued known edge out of s among
the available action types and f* its value. A *rule* decides between
- refine: rho ~ N(mu, Sigma) of e* (wrapped for theta, clipped to the box for GRASP), and
- coverage: an action type uniformly among the available ones, then its next LHS point at s.
Rules (LearnerConfig.rule): "greedy" refines iff f* > tau; "mixed" refines iff f* > tau and a coin
with P = p_refine says so; "value" refines with probability min(1, f* / value_scale), so an edge's
pull fades as its value is consumed; "coverage" never refines (the default: on the simulator,
refinement only took samples away from coverage, docs/learner.md). With no known edge out of s,
every rule covers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from atglab.schemas import SELECTIONS
from learn import _config
from learn._actions import ActionSpace
from learn._config import LearnerConfig
from learn._coverage import Coverage
from learn._model import Model


@dataclass(frozen=True)
class Selection:
    """The chosen action, its parameters and how it was chosen (`coverage`/`refine`/`random`)."""

    action: str
    rho: np.ndarray
    selection: str

    def __post_init__(self) -> None:
        if self.selection not in SELECTIONS:
            raise ValueError(f"selection must be one of {SELECTIONS}, got {self.selection!r}")


Rule = Callable[[float, np.random.Generator, LearnerConfig], bool]


def _greedy(f: float, rng: np.random.Generator, cfg: LearnerConfig) -> bool:
    return f > cfg.tau


def _mixed(f: float, rng: np.random.Generator, cfg: LearnerConfig) -> bool:
    coin = rng.random() < cfg.p_refine  # drawn every time, so draws never depend on f
    return f > cfg.tau and coin


def _value(f: float, rng: np.random.Generator, cfg: LearnerConfig) -> bool:
    return rng.random() < min(1.0, f / cfg.value_scale)


def _coverage(f: float, rng: np.random.Generator, cfg: LearnerConfig) -> bool:
    return False  # never refine: every action is the next LHS point of (s, type)


# Keyed by the names LearnerConfig validates against, so the two lists cannot drift apart.
RULES: dict[str, Rule] = dict(zip(_config.RULES, (_greedy, _mixed, _value, _coverage), strict=True))


def _draw(space: ActionSpace, mu: np.ndarray, sigma: np.ndarray, rng: np.random.Generator):
    if space.dim == 0:
        return np.empty(0)
    if space.dim == 1:
        rho = mu + np.sqrt(sigma[0, 0]) * rng.standard_normal(1)
    else:
        rho = rng.multivariate_normal(mu, sigma, method="eigh")  # Sigma may be rank-deficient
    return space.project(rho)


class ImslPolicy:
    def __init__(self, config: LearnerConfig, model: Model, rng: np.random.Generator, seed: int):
        self._config = config
        self._model = model
        self._rng = rng
        self._rule = RULES[config.rule]
        self._coverage = Coverage(seed, model.spaces, config.lhs_batch)

    def select(self, aspect: str, available: tuple[str, ...]) -> Selection:
        atg = self._model.atg
        edges = [e for e in atg.out.get(aspect, ()) if e.key[1] in available]
        best, f = self._model.q.best(edges)
        if best is not None and self._rule(f, self._rng, self._config):
            action = best.key[1]
            rho = _draw(self._model.spaces[action], best.mu, best.sigma, self._rng)
            return Selection(action, rho, "refine")
        action = available[int(self._rng.integers(len(available)))]
        return Selection(action, self._coverage.next(aspect, action), "coverage")


class RandomPolicy:
    """Baseline: uniform action type, uniform rho in the box; the model memorises the outcomes."""

    def __init__(self, config: LearnerConfig, model: Model, rng: np.random.Generator, seed: int):
        self._model = model
        self._rng = rng

    def select(self, aspect: str, available: tuple[str, ...]) -> Selection:
        action = available[int(self._rng.integers(len(available)))]
        space = self._model.spaces[action]
        rho = space.project(space.from_unit(self._rng.random(space.dim)))
        return Selection(action, rho, "random")


POLICIES = dict(zip(_config.POLICIES, (ImslPolicy, RandomPolicy), strict=True))
