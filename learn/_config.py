"""LearnerConfig: every knob of the learner in one frozen, self-validating record.

To and from plain dicts (TOML, manifest.json) through atglab.config_io.to_dict / from_dict.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from atglab.config_io import ConfigError, from_dict
from learn._actions import DEFAULT_GRASP_BOX

POLICIES = ("imsl", "random")
RULES = ("coverage", "plan")
COVERAGE_SEQUENCES = ("lhs", "sobol")
# Once an (aspect, type) has drawn this many coverage points, its batches have `late_batch`
# points (docs/learner.md, coverage batches that widen): every batch must divide it.
LATE_AFTER = 64
# The "plan" rule's constants, each chosen by a study in docs/learner.md:
LOOKAHEAD = 1.0  # weight of the value waiting at the predicted next aspect
GRASP_TRIES = 24  # GRASPs at an aspect before its values alone decide
DISCOVERY_BATCH = 32  # Sobol block an ORBIT batch is drawn on to while edges are missing
# Parameters a stored config (a run's manifest) may name although the learner fixes them: each
# is read only at the value the learner uses (None: any, it configured no rule offered).
FIXED: dict[str, Any] = {
    "lookahead": LOOKAHEAD,
    "grasp_tries": GRASP_TRIES,
    "grasp_discovery": "both",
    "seek_missing": False,
    "discovery_batch": DISCOVERY_BATCH,
    "late_after": LATE_AFTER,
    "p_refine": None,
    "value_scale": None,
    "tau": None,
}


@dataclass(frozen=True)
class LearnerConfig:
    """Values, rewards and selection parameters (docs/learner.md explains each)."""

    alpha: float = 1.0
    gamma: float = 0.0
    epsilon: float = 0.01
    prior_width: float = 0.1
    policy: str = "imsl"
    rule: str = "plan"  # the best measured (docs/learner.md)
    lhs_batch: int = 16
    coverage: str = "sobol"
    orbit_batch: int = 8  # measured: docs/learner.md, coverage batches that widen
    late_batch: int = 32
    stop_visits: int = 16
    grasp_box: tuple[tuple[float, float], ...] = DEFAULT_GRASP_BOX

    def __post_init__(self) -> None:
        batches = (
            ("lhs_batch", self.lhs_batch),
            ("orbit_batch", self.orbit_batch),
            ("late_batch", self.late_batch),
        )
        checks = [
            (0.0 < self.alpha <= 1.0, "alpha must be in (0, 1]"),
            (0.0 <= self.gamma < 1.0, "gamma must be in [0, 1)"),
            (self.epsilon > 0.0, "epsilon must be > 0"),
            (0.0 < self.prior_width, "prior_width must be > 0"),
            (self.policy in POLICIES, f"policy must be one of {', '.join(POLICIES)}"),
            (self.rule in RULES, f"rule must be one of {', '.join(RULES)}"),
            (isinstance(self.lhs_batch, int) and self.lhs_batch >= 1, "lhs_batch must be >= 1"),
            (
                self.coverage in COVERAGE_SEQUENCES,
                f"coverage must be one of {', '.join(COVERAGE_SEQUENCES)}",
            ),
            *(
                (isinstance(size, int) and size >= 0, f"{name} must be an int >= 0")
                for name, size in batches[1:]
            ),
            *(
                (
                    self.coverage != "sobol" or not (size & (size - 1)),
                    f"{name} must be a power of 2 with coverage = sobol",
                )
                for name, size in batches
                if isinstance(size, int)
            ),
            (
                not self.late_batch
                or all(
                    isinstance(b, int) and b > 0 and LATE_AFTER % b == 0
                    for b in (self.lhs_batch, self.orbit_batch or self.lhs_batch, self.late_batch)
                ),
                f"with late_batch on, every batch must divide {LATE_AFTER}",
            ),
            (
                isinstance(self.stop_visits, int) and self.stop_visits >= 0,
                "stop_visits must be an int >= 0",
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


def stored_config(data: dict[str, Any], where: str = "") -> LearnerConfig:
    """A stored learner config (manifest.json's extra.learner, a --config JSON): from_dict, with
    the FIXED parameters accepted at the learner's own value and dropped, so that a run whose
    manifest names them still replays. Any other value is a ConfigError naming the field."""
    for name, value in FIXED.items():
        if name in data and value is not None and data[name] != value:
            path = f"{where}.{name}" if where else name
            raise ConfigError(f"'{path}' = {data[name]!r}: the learner only runs {value!r}")
    return from_dict(LearnerConfig, {k: v for k, v in data.items() if k not in FIXED}, where)
