"""The geometric stand-in (a development aid) and the comparison harness built on it."""

import math

import numpy as np
import pytest

from lab.compare import Result, compare, format_table
from lab.standin import ASPECTS, StandIn, aspect_index, ground_truth, make_standin
from lab.variants import VARIANTS, Variant, pick
from learn import Learner, LearnerConfig, closed_loop


def test_eight_aspects_and_64_edges_at_multiples_of_a_quarter_turn():
    truth = ground_truth(360)
    assert len(set(ASPECTS)) == 8 and len(truth) == 64
    eighths = np.array(list(truth.values())) / (math.pi / 4)
    np.testing.assert_allclose(eighths, np.round(eighths), atol=5e-3)  # grid resolution


def test_sectors():
    deg = np.radians
    assert [ASPECTS[i] for i in aspect_index(deg([0, 24, 26, 64, 66, -30, 180]))] == [
        "ARtag:0",
        "ARtag:0",
        "ARtag:0 ARtag:1",
        "ARtag:0 ARtag:1",
        "ARtag:1",
        "ARtag:3 ARtag:0",
        "ARtag:2",
    ]


def test_env_is_seeded_and_grasps():
    runs = []
    for seed in (1, 1, 2):
        aspect, env = make_standin(seed)
        runs.append([aspect] + [env(aspect, "ORBIT", np.array([0.7])) for _ in range(20)])
    assert runs[0] == runs[1] != runs[2]
    env = StandIn(0)
    start = env.reset()
    held = env(start, "GRASP", np.array([0.0, 0.0, 0.0]))
    assert held.endswith("| grasp") and not env(held, "RELEASE", np.empty(0)).endswith("| grasp")
    assert not env(start, "GRASP", np.array([0.0, 0.07, 0.0])).endswith("| grasp")  # off-centre


def test_compare_runs_every_variant_and_formats_a_table():
    variants = {"imsl": Variant(LearnerConfig()), "random": Variant(LearnerConfig(policy="random"))}
    results = compare(make_standin, ground_truth(180), (20, 40), range(2), variants)
    assert {(r.variant, r.steps) for r in results} == {(v, s) for v in variants for s in (20, 40)}
    assert all(isinstance(r, Result) and 0 <= r.error <= math.pi for r in results)
    table = format_table(results)
    assert table.count("\n") == 3 and "| imsl |" in table


def test_learner_discovers_most_of_the_stand_in_in_300_actions():
    learner = Learner(LearnerConfig(), seed=0)
    aspect, env = make_standin(0)
    for _ in closed_loop(learner, env, aspect, 300):
        pass
    assert len(learner.model.atg.orbit_means()) >= 60


def test_every_study_draws_its_variants_from_the_one_registry():
    assert list(VARIANTS) == ["random", "paper", "plan (default)"]
    assert list(pick(["paper", "random"])) == ["paper", "random"]
    with pytest.raises(ValueError, match="unknown variant 'nope'"):
        pick(["random", "nope"])
