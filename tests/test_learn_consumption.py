"""Values are consumed: on an offline world the mean f falls below epsilon and Algorithm 1 stops
by itself within a bound; the paper's discounted backup keeps the values up (the negative twin).

The offline world here is built from a hand-made aspect map (the stand-in's geometry: 8 aspects,
50 and 40 degree sectors) rather than a ground-truth build, so the test needs no simulator.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from analyze.truth.offline_world import OfflineWorld, WorldData
from bench.standin import ASPECTS, aspect_index
from learn import Learner, LearnerConfig, closed_loop

BOUND = 1000  # actions; the default learner stops after 570-740 here (6 seeds)
PHI = np.arange(180) * 2 * math.pi / 180 - math.pi
WORLD = WorldData(PHI, tuple(ASPECTS[i] for i in aspect_index(PHI)), ())


def _run(config: LearnerConfig, seed: int) -> tuple[int | None, float, Learner]:
    env = OfflineWorld(WORLD, seed)
    aspect = env.reset()
    learner = Learner(config, reward="meanvar", seed=seed)
    stop = None
    for turn in closed_loop(learner, env, aspect, BOUND):
        if learner.converged():
            stop = turn.step + 1
            break
    f = learner.model.q.f
    return stop, sum(f.values()) / len(f), learner


@pytest.mark.parametrize("seed", [0, 3])
def test_default_learner_consumes_its_values_and_stops(seed):
    stop, mean_f, learner = _run(LearnerConfig(), seed)
    assert stop is not None and stop < BOUND
    assert mean_f < learner.config.epsilon
    assert max(learner.model.q.f.values()) < learner.config.epsilon
    assert len(learner.model.atg.orbit_means()) == 64  # stopped with every transition found


def test_a_discounted_backup_keeps_values_up():
    # Negative twin: the same learner with gamma = 0.5 bootstraps every edge from its neighbours'
    # values, so f stays near epsilon and Algorithm 1 does not stop within the bound.
    stop, mean_f, _ = _run(LearnerConfig(alpha=0.5, gamma=0.5), 0)
    assert stop is None and mean_f > 0.01
