"""Learner timings: `python -m bench.learner`.

Prints `replay_500: N s` and `replay_100k: N s` (the whole `learn replay` of a synthetic 500-step
and 100,000-experience stand-in table: read, validate, replay, write; targets <= 0.2 s and <= 10 s)
and `learner_select_update: N us` (one select + update of the default imsl learner, environment
time excluded).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from atglab.parts import write_part
from bench.standin import make_standin, rollout
from learn import Learner, LearnerConfig, replay_run


def _replay_seconds(steps: int, policy: str, repeats: int) -> float:
    aspect, env = make_standin(0)
    table = rollout(Learner(LearnerConfig(policy=policy), seed=0), env, aspect, steps)
    with tempfile.TemporaryDirectory() as tmp:
        write_part(Path(tmp), "experiences", 0, table)
        best = float("inf")
        for _ in range(repeats):
            start = time.perf_counter()
            replay_run(Path(tmp), "diffvar", LearnerConfig())
            best = min(best, time.perf_counter() - start)
    return best


def _select_update_us(steps: int = 3000) -> float:
    learner = Learner(LearnerConfig(), seed=0)
    aspect, env = make_standin(0)
    spent = 0.0
    for step in range(steps):
        start = time.perf_counter()
        sel = learner.select(aspect)
        spent += time.perf_counter() - start
        after = env(aspect, sel.action, sel.rho)
        start = time.perf_counter()
        learner.update(aspect, sel.action, sel.rho, after, step)
        spent += time.perf_counter() - start
        aspect = after
    return spent / steps * 1e6


def main() -> None:
    print(f"replay_500: {_replay_seconds(500, 'imsl', repeats=5):.3f} s")
    # the random policy makes the big table quickly; replay cost does not depend on the policy
    print(f"replay_100k: {_replay_seconds(100_000, 'random', repeats=1):.2f} s")
    print(f"learner_select_update: {_select_update_us():.0f} us")


if __name__ == "__main__":
    main()
