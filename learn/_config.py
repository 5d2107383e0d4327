"""LearnerConfig: every knob of the learner in one frozen, self-validating record.

To and from plain dicts (TOML, manifest.json) through atglab.config_io.to_dict / from_dict.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from learn._actions import DEFAULT_GRASP_BOX

POLICIES = ("imsl", "random")
RULES = ("greedy", "mixed", "value", "coverage", "plan")
COVERAGE_SEQUENCES = ("lhs", "sobol")
GRASP_DISCOVERY = ("held", "both")


@dataclass(frozen=True)
class LearnerConfig:
    """Values, rewards and selection parameters (docs/learner.md explains each).

    alpha, gamma: Q-value iteration learning rate and discount. epsilon: Algorithm 1 stops once
    every f(s, a, s') < epsilon. prior_width: the n = 1 edge std as a fraction of the box width.
    policy: "imsl" (the paper's) or "random". rule: how imsl chooses refine vs coverage:
    "greedy" refines when the best edge out of s has f > tau; "mixed" also needs a coin with
    P = p_refine; "value" refines with probability min(1, f / value_scale); "coverage" never
    refines; "plan" (the default, best measured) never refines either, but lets the forward
    model and the values choose which coverage point to spend next (docs/learner.md).
    lookahead: for "plan", the weight of the value waiting at the predicted next aspect.
    lhs_batch: points per coverage batch per (aspect, action type). coverage: "lhs" (a fresh
    Latin hypercube per batch) or "sobol" (one scrambled Sobol sequence per (aspect, type),
    stratified at every scale; lhs_batch must then be a power of 2). orbit_batch (0: lhs_batch):
    ORBIT's own batch. late_batch (0: off): every type's batch once an (aspect, type) has drawn
    late_after points (a multiple of every batch, so the Sobol blocks stay aligned): small
    batches while the edges' means are being pinned (less reordering, less bias), a wide one
    later so the values can re-sample the edges still surprising and the values are consumed
    (docs/learner.md). stop_visits: Algorithm 1
    stops only once every visual aspect was also acted from this often (0: values alone), so a
    graph whose few known edges are consumed cannot stop before its aspects are covered.
    grasp_tries: for "plan", GRASPs at an aspect where none has held yet before its values alone
    decide. grasp_discovery: for "plan", which GRASP outcomes an aspect must have shown before
    its values alone decide: "held" (a grasp into its grasp aspect) or "both" (also a failed
    grasp, the view itself), each within the same grasp_tries. seek_missing: for "plan", an
    aspect that still has fewer ORBIT edges than there are known visual aspects is worth the top
    value (1) to the lookahead, as one never acted from is, so ORBITs travel there.
    discovery_batch (0: off; default 32; a power of 2): for "plan" with Sobol coverage (ignored
    with LHS), while an aspect still has fewer ORBIT edges than there are known visual aspects,
    its current ORBIT batch is drawn on to the next multiple of this, so the most-unknown picks
    can take several points of the unexplored stratum in a row while the block stays stratified.
    grasp_box: GRASP's (low, high) per x, y, z.
    """

    alpha: float = 1.0
    gamma: float = 0.0
    epsilon: float = 0.01
    prior_width: float = 0.1
    policy: str = "imsl"
    rule: str = "plan"  # the best measured (docs/learner.md)
    tau: float = 0.05
    p_refine: float = 0.2
    value_scale: float = 2.0
    lookahead: float = 1.0
    lhs_batch: int = 16
    coverage: str = "sobol"
    orbit_batch: int = 8  # measured: docs/learner.md, coverage batches that widen
    late_batch: int = 32
    late_after: int = 64
    stop_visits: int = 16
    grasp_tries: int = 24
    grasp_discovery: str = "both"  # measured: docs/learner.md, failed grasps found too
    seek_missing: bool = False
    discovery_batch: int = 32  # measured: docs/learner.md, discovery batches (session 12)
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
            (self.lookahead >= 0.0, "lookahead must be >= 0"),
            (
                self.coverage in COVERAGE_SEQUENCES,
                f"coverage must be one of {', '.join(COVERAGE_SEQUENCES)}",
            ),
            (
                self.coverage != "sobol" or not (self.lhs_batch & (self.lhs_batch - 1)),
                "lhs_batch must be a power of 2 with coverage = sobol",
            ),
            *(
                (
                    isinstance(size, int) and size >= 0,
                    f"{name} must be an int >= 0",
                )
                for name, size in (
                    ("orbit_batch", self.orbit_batch),
                    ("late_batch", self.late_batch),
                )
            ),
            *(
                (
                    self.coverage != "sobol" or not (size & (size - 1)),
                    f"{name} must be a power of 2 with coverage = sobol",
                )
                for name, size in (
                    ("orbit_batch", self.orbit_batch),
                    ("late_batch", self.late_batch),
                )
                if isinstance(size, int)
            ),
            (
                not self.late_batch
                or (
                    isinstance(self.late_after, int)
                    and self.late_after >= 0
                    and all(
                        isinstance(b, int) and b > 0 and self.late_after % b == 0
                        for b in (
                            self.lhs_batch,
                            self.orbit_batch or self.lhs_batch,
                            self.late_batch,
                        )
                    )
                ),
                "late_after must be an int >= 0, a multiple of every batch",
            ),
            (
                isinstance(self.stop_visits, int) and self.stop_visits >= 0,
                "stop_visits must be an int >= 0",
            ),
            (
                isinstance(self.grasp_tries, int) and self.grasp_tries >= 0,
                "grasp_tries must be an int >= 0",
            ),
            (
                self.grasp_discovery in GRASP_DISCOVERY,
                f"grasp_discovery must be one of {', '.join(GRASP_DISCOVERY)}",
            ),
            (isinstance(self.seek_missing, bool), "seek_missing must be true or false"),
            (
                isinstance(self.discovery_batch, int)
                and self.discovery_batch >= 0
                and not (self.discovery_batch & (self.discovery_batch - 1)),
                # A block no larger than a batch never extends it; late_after is a multiple of
                # the (power-of-2) late batch, so a smaller block never runs past it.
                "discovery_batch must be 0 or a power of 2",
            ),
            (len(self.grasp_box) == 3, "grasp_box needs (low, high) for x, y, z"),
        ]
        for ok, message in checks:
            if not ok:
                raise ValueError(f"LearnerConfig: {message}")
        box = tuple((float(lo), float(hi)) for lo, hi in self.grasp_box)
        if any(not (math.isfinite(lo) and math.isfinite(hi) and lo < hi) for lo, hi in box):
            raise ValueError("LearnerConfig: grasp_box needs finite low < high per axis")
        object.__setattr__(self, "grasp_box", box)  # lists from JSON become hashable tuples
