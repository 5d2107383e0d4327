"""Learner: the model (ATG, values, reward) plus a policy, fed one experience at a time.

    learner = Learner(LearnerConfig(), reward="diffvar", actions=("ORBIT",), seed=123)
    sel = learner.select(aspect, grasping)              # -> Selection(action, rho, selection)
    out = learner.update(aspect, sel.action, sel.rho, aspect_after, step)  # -> Update

The collector logs `out.reward` and `out.value`; `learn replay` recomputes them with the same
`Model.update`, so replaying with the run's reward reproduces them exactly.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pyarrow as pa

from atglab.seeding import Stream, make_rng
from learn._actions import (
    LIFT,
    PLACE,
    RELEASE,
    available_actions,
    check_action_set,
    is_grasping,
    is_lifted,
)
from learn._config import LearnerConfig
from learn._model import Model, Update
from learn._policy import POLICIES, Selection
from learn._replay import validate


class Learner:
    def __init__(
        self,
        config: LearnerConfig,
        reward: str = "diffvar",
        actions: Sequence[str] = ("ORBIT",),
        seed: int = 0,
    ) -> None:
        self.config = config
        self.actions = check_action_set(actions)
        self.seed = seed
        self.model = Model(config, reward)
        rng = make_rng(seed, Stream.POLICY)
        self._policy = POLICIES[config.policy](config, self.model, rng, seed, self.actions)

    def select(self, aspect: str, grasping: bool = False, lifted: bool = False) -> Selection:
        """Choose the next action at `aspect`: RELEASE (and LIFT) while grasping (the flag or
        `| grasp`), PLACE alone while lifted (the flag or `| grasp lifted`)."""
        lifted = lifted or is_lifted(aspect)
        available = available_actions(self.actions, grasping or is_grasping(aspect), lifted)
        return self._policy.select(aspect, available)

    def update(
        self,
        aspect_before: str,
        action: str,
        rho: np.ndarray | Sequence[float],
        aspect_after: str,
        step: int,
    ) -> Update:
        """Learn from one executed action; returns its reward and the updated f(s, a, s')."""
        return self.model.update(aspect_before, action, rho, aspect_after, step)

    def converged(self) -> bool:
        """Algorithm 1's stopping test: every f(s, a, s') < epsilon."""
        return self.model.converged()

    def resume(self, experiences: pa.Table) -> None:
        """Rebuild the state of an interrupted run by replaying its log through select + update.

        Raises ValueError if a logged action, rho or selection differs from what this learner
        selects, i.e. the log came from another seed, config or code version. The log does not
        hold the `grasping` and `lifted` flags; they are recovered exactly from the action, since
        RELEASE and LIFT are available if and only if the robot was grasping (on the floor), and
        PLACE if and only if it was lifted.
        """
        log = validate(experiences)
        for i in range(log.n):
            action = log.action[i]
            sel = self.select(
                log.aspect_before[i], grasping=action in (RELEASE, LIFT), lifted=action == PLACE
            )
            rho = log.rho(i)
            if (
                sel.action != log.action[i]
                or sel.selection != log.selection[i]
                or not np.array_equal(sel.rho, rho)
            ):
                raise ValueError(
                    f"resume diverged at step {i}: logged {log.action[i]} {rho.tolist()} "
                    f"({log.selection[i]}), selected {sel.action} {sel.rho.tolist()} "
                    f"({sel.selection})"
                )
            self.update(log.aspect_before[i], log.action[i], rho, log.aspect_after[i], i)
