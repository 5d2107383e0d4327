"""The learner: the Aspect Transition Graph, intrinsic rewards, values and action selection.

The names below are the public API (docs/learner.md, *Public API*); everything else is private to
the package.
"""

import atglab  # noqa: F401  (first: it pins the BLAS kernels before numpy loads)

# isort: split

from learn._actions import available_actions
from learn._config import POLICIES, LearnerConfig, stored_config
from learn._experience import experience_row
from learn._learner import Learner
from learn._loop import LoopStep, closed_loop
from learn._model import Model, Update
from learn._policy import Selection
from learn._replay import ReplayError, ReplayMismatch, replay, validate
from learn._rewards import REWARDS, get_reward
from learn._run import replay_run

__all__ = [
    "available_actions",
    "closed_loop",
    "POLICIES",
    "REWARDS",
    "Learner",
    "LearnerConfig",
    "LoopStep",
    "Model",
    "ReplayError",
    "ReplayMismatch",
    "Selection",
    "Update",
    "get_reward",
    "replay",
    "replay_run",
    "experience_row",
    "stored_config",
    "validate",
]
