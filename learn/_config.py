"""LearnerConfig: every knob of the learner in one frozen, self-validating record.

To and from plain dicts (TOML, manifest.json) through atglab.config_io.to_dict / from_dict.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from learn._actions import DEFAULT_GRASP_BOX

POLICIES = ("imsl", "random")
RULES = ("greedy", "mixed", "value", "coverage")


@dataclass(frozen=True)
class LearnerConfig:
    """Values, rewards and selection parameters (docs/learner.md explains each).

    alpha, gamma: Q-value iteration learning rate and discount. epsilon: Algorithm 1 stops once
    every f(s, a, s') < epsilon. prior_width: the n = 1 edge std as a fraction of the box width.
    policy: "imsl" (the paper's) or "random". rule: how imsl chooses refine vs coverage:
    "greedy" refines when the best edge out of s has f > tau; "mixed" also needs a coin with
    P = p_refine; "value" refines with probability min(1, f / value_scale); "coverage" never
    refines (the default, best measured). lhs_batch: points per
    Latin hypercube batch per (aspect, action type). grasp_box: GRASP's (low, high) per x, y, z.
    """

    alpha: float = 0.5
    gamma: float = 0.5
    epsilon: float = 0.01
    prior_width: float = 0.1
    policy: str = "imsl"
    rule: str = "coverage"  # the best measured on the simulator (docs/learner.md)
    tau: float = 0.05
    p_refine: float = 0.2
    value_scale: float = 2.0
    lhs_batch: int = 16
    grasp_box: tuple[tuple[float, float], ...] = DEFAULT_GRASP_BOX

    def __post_init__(self) -> None:
        checks = [
            (0.0 < self.alpha <= 1.0, "alpha must be in (0, 1]"),
            (0.0 <= self.gamma < 1.0, "gamma must be in [0, 1)"),
            (self.epsilon > 0.0, "epsilon must be > 0"),
            (0.0 < self.prior_width, "prior_width must be > 0"),
            (self.policy in POLICIES, f"policy must be one of {', '.join(POLICIES)}"),
            (self.rule in RULES, f"rule must be one of {', '.join(RULES)}"),
            (self.tau >= 0.0, "tau must be >= 0"),
            (0.0 <= self.p_refine <= 1.0, "p_refine must be in [0, 1]"),
            (self.value_scale > 0.0, "value_scale must be > 0"),
            (isinstance(self.lhs_batch, int) and self.lhs_batch >= 1, "lhs_batch must be >= 1"),
            (len(self.grasp_box) == 3, "grasp_box needs (low, high) for x, y, z"),
        ]
        for ok, message in checks:
            if not ok:
                raise ValueError(f"LearnerConfig: {message}")
        box = tuple((float(lo), float(hi)) for lo, hi in self.grasp_box)
        if any(not (math.isfinite(lo) and math.isfinite(hi) and lo < hi) for lo, hi in box):
            raise ValueError("LearnerConfig: grasp_box needs finite low < high per axis")
        object.__setattr__(self, "grasp_box", box)  # lists from JSON become hashable tuples
