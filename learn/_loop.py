"""The closed loop of a learner with a world that needs no simulator: select, act, update.

A stand-in, an offline world or any `env(aspect, action, rho) -> aspect` drives a learner the same
way; `closed_loop` is that loop once, for the studies and tests that run it (the collector has its
own, with the real world, perception and logging: collect/rollout.py on collect/driver.py).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from learn._learner import Learner
from learn._model import Update
from learn._policy import Selection

Env = Callable[[str, str, np.ndarray], str]


@dataclass(frozen=True)
class LoopStep:
    """One turn of the loop: the aspect acted from, the choice, where it led, the update."""

    step: int
    before: str
    selection: Selection
    after: str
    update: Update


def closed_loop(learner: Learner, env: Env, aspect: str, steps: int) -> Iterator[LoopStep]:
    """Run up to `steps` select/act/update turns from `aspect`, yielding each after its update
    (stop iterating to stop early, e.g. once `learner.converged()`). A world that knows its
    hands (`env.hands() -> (grasping, lifted)`) tells the selection, as the collector's world
    does, even where the aspect does not show it."""
    hands = getattr(env, "hands", None)
    for step in range(steps):
        grasping, lifted = hands() if hands is not None else (False, False)
        sel = learner.select(aspect, grasping, lifted)
        after = env(aspect, sel.action, sel.rho)
        update = learner.update(aspect, sel.action, sel.rho, after, step)
        yield LoopStep(step, aspect, sel, after, update)
        aspect = after
