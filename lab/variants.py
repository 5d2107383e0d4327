"""The one registry of learner variants the studies compare (docs/learner.md says what each scored).

A variant is a learner config and the reward it learns with: the default, the paper's learner
(lab/configs/paper.toml, also a `--config` for collect and analyze table) and random. Every study
runs them all unless told names; the first name is the baseline of its p-values.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from collect.checks import load_config
from learn import LearnerConfig

PAPER_CONFIG = Path(__file__).parent / "configs" / "paper.toml"


@dataclass(frozen=True)
class Variant:
    config: LearnerConfig
    reward: str = "meanvar"


def _from_file(path: Path) -> Variant:
    config = load_config(path)
    return Variant(config.learner, config.reward)


VARIANTS: dict[str, Variant] = {
    "random": Variant(LearnerConfig(policy="random")),
    "paper": _from_file(PAPER_CONFIG),
    "plan (default)": Variant(LearnerConfig()),
}


def pick(names: tuple[str, ...] | list[str]) -> dict[str, Variant]:
    """The named variants, in order; ValueError naming an unknown one."""
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        raise ValueError(f"unknown variant {unknown[0]!r}; known: {', '.join(VARIANTS)}")
    return {n: VARIANTS[n] for n in names}
