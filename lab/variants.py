"""The one registry of learner variants the studies compare (docs/learner.md says what each scored).

A variant is a learner config and the reward it learns with. Each study runs a default subset of
names, and takes others by name; the first name of a subset is the baseline of its p-values.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from learn import LearnerConfig


@dataclass(frozen=True)
class Variant:
    config: LearnerConfig
    reward: str = "meanvar"


# The default before the wave-2 learner: coverage over LHS, gamma 0.5, no visit-based stop.
_OLD: dict[str, Any] = dict(
    rule="coverage",
    coverage="lhs",
    alpha=0.5,
    gamma=0.5,
    stop_visits=0,
    orbit_batch=0,
    late_batch=0,
    discovery_batch=0,
)
# Coverage batches of 16 throughout: the `plan` default before the widening schedule.
_B16: dict[str, Any] = dict(orbit_batch=0, late_batch=0, discovery_batch=0)

VARIANTS: dict[str, Variant] = {
    "random": Variant(LearnerConfig(policy="random")),
    "greedy": Variant(LearnerConfig(rule="greedy")),
    "mixed": Variant(LearnerConfig(rule="mixed")),
    "value": Variant(LearnerConfig(rule="value")),
    "coverage-lhs (old default)": Variant(LearnerConfig(**_OLD), "diffvar"),
    "coverage-sobol": Variant(LearnerConfig(rule="coverage")),
    "plan-lhs": Variant(LearnerConfig(coverage="lhs", **_B16)),
    "plan, lookahead 0": Variant(LearnerConfig(lookahead=0.0)),
    "plan, gamma 0.5 alpha 0.5": Variant(LearnerConfig(alpha=0.5, gamma=0.5)),
    "plan, batch 8": Variant(LearnerConfig(lhs_batch=8, **_B16)),
    "plan, batch 32": Variant(LearnerConfig(lhs_batch=32, **_B16)),
    "plan, batch 8 then 16 after 64": Variant(LearnerConfig(lhs_batch=8, late_batch=16)),
    "plan, batch 8 then 32 after 64": Variant(LearnerConfig(lhs_batch=8, late_batch=32)),
    "plan, batch 8 then 64 after 64": Variant(LearnerConfig(lhs_batch=8, late_batch=64)),
    "plan, batch 8 then 128 after 128": Variant(
        LearnerConfig(lhs_batch=8, late_batch=128, late_after=128)
    ),
    "plan, batch 8 then 32 after 32": Variant(
        LearnerConfig(lhs_batch=8, late_batch=32, late_after=32)
    ),
    "plan, batch 8 then 16 after 32": Variant(
        LearnerConfig(lhs_batch=8, late_batch=16, late_after=32)
    ),
    "plan, batch 16 (previous default)": Variant(LearnerConfig(**_B16)),
    "plan, 8 then 32 after 128": Variant(LearnerConfig(late_after=128)),
    "plan, 8 then 64 after 128": Variant(LearnerConfig(late_batch=64, late_after=128)),
    "plan, grasp discovery held (previous default)": Variant(LearnerConfig(grasp_discovery="held")),
    "plan, 12 grasp tries": Variant(LearnerConfig(grasp_tries=12)),
    "plan, grasp discovery held, seek missing": Variant(
        LearnerConfig(grasp_discovery="held", seek_missing=True)
    ),
    "plan, seek missing": Variant(LearnerConfig(seek_missing=True)),
    "plan, no discovery batch (previous default)": Variant(LearnerConfig(discovery_batch=0)),
    "plan, discovery batch 16": Variant(LearnerConfig(discovery_batch=16)),
    "plan, discovery batch 64": Variant(LearnerConfig(discovery_batch=64)),
    "plan (default)": Variant(LearnerConfig()),
}

RULE_VARIANTS = ("random", "greedy", "mixed", "value", "coverage-sobol", "plan (default)")
OFFLINE_VARIANTS = (
    "random",
    "coverage-lhs (old default)",
    "coverage-sobol",
    "plan-lhs",
    "plan, lookahead 0",
    "plan, gamma 0.5 alpha 0.5",
    "plan (default)",
)


def pick(names: tuple[str, ...] | list[str]) -> dict[str, Variant]:
    """The named variants, in order; ValueError naming an unknown one."""
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        raise ValueError(f"unknown variant {unknown[0]!r}; known: {', '.join(VARIANTS)}")
    return {n: VARIANTS[n] for n in names}
