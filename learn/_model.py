"""The learner's model: the ATG, its values and a reward -- the part replay rebuilds.

`Model.update` is the one code path for an experience, online (inside the collector, through
`Learner.update`) and offline (`learn replay`); it never consults the policy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from learn._actions import action_spaces, is_grasping
from learn._atg import ATG
from learn._config import LearnerConfig
from learn._rewards import get_reward
from learn._values import QTable


@dataclass(frozen=True)
class Update:
    """The intrinsic reward of one experience and the updated f(s, a, s') of its edge."""

    reward: float
    value: float


class Model:
    def __init__(self, config: LearnerConfig, reward: str) -> None:
        self.config = config
        self.reward_name = reward
        self._reward = get_reward(reward)
        self.spaces = action_spaces(config.grasp_box)
        self.atg = ATG(self.spaces, config.prior_width)
        self.q = QTable(self.atg, config.alpha, config.gamma, config.epsilon)
        # Visual aspects acted from fewer than stop_visits times: the stop test waits for them.
        self._short: set[str] = set()

    def update(
        self, s: str, action: str, rho: np.ndarray | Sequence[float], s2: str, step: int
    ) -> Update:
        """Learn from <s, action, rho, s'>: store rho on its edge, reward, back up f(s, a, s')."""
        space = self.spaces.get(action)
        if space is None:
            raise ValueError(f"unknown action {action!r}; known: {', '.join(self.spaces)}")
        rho = space.canonical(np.array(rho, dtype=float).reshape(-1))  # own copy
        quota = self.config.stop_visits
        if quota:
            self._short.update(a for a in (s, s2) if a not in self.atg.nodes and not is_grasping(a))
        obs = self.atg.observe(s, action, rho, s2, step)
        if self.atg.nodes[s].visits >= quota:
            self._short.discard(s)
        reward = self._reward(obs)
        return Update(reward, self.q.update(obs.edge.key, reward))

    def converged(self) -> bool:
        """Algorithm 1's stop: every f(s, a, s') < epsilon, and every visual aspect acted from
        at least `stop_visits` times."""
        return self.q.converged() and not self._short
