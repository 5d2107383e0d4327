"""The geometric stand-in the learner tests run on (bench.standin); the offline study's variants."""

import math

import numpy as np

from bench.standin import ASPECTS, StandIn, aspect_index, ground_truth, make_standin
from lab.offline_study import VARIANTS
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


def test_learner_discovers_most_of_the_stand_in_in_300_actions():
    learner = Learner(LearnerConfig(), seed=0)
    aspect, env = make_standin(0)
    for _ in closed_loop(learner, env, aspect, 300):
        pass
    assert len(learner.model.atg.orbit_means()) >= 60


def test_the_offline_study_compares_random_the_paper_and_the_default():
    assert list(VARIANTS) == ["random", "paper", "plan (default)"]
    paper = VARIANTS["paper"]
    assert (paper.config.rule, paper.config.coverage) == ("coverage", "lhs")
    assert paper.reward == "diffvar"
