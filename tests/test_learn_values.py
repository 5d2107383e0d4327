"""Q-value iteration: the update rule, the O(1) stopping test against a brute-force oracle, and
convergence on a stationary world."""

import pytest

from atglab.seeding import make_rng
from bench.standin import make_standin
from learn import Learner, LearnerConfig, Model, closed_loop


def test_update_rule_by_hand():
    model = Model(LearnerConfig(alpha=0.5, gamma=0.5), "novelty")
    assert model.update("a", "ORBIT", [0.1], "b", 0).value == pytest.approx(0.5)  # 0.5 * (1 + 0)
    # b -> a: new edge, r = 1, next max over out(a) = 0.5.
    assert model.update("b", "ORBIT", [0.1], "a", 1).value == pytest.approx(0.5 * (1 + 0.25))
    # a -> b again: r = 1/2, next max over out(b) = 0.625; f = 0.5 + 0.5 (0.5 + 0.3125 - 0.5)
    assert model.update("a", "ORBIT", [0.1], "b", 2).value == pytest.approx(0.65625)


def test_converged_matches_brute_force_oracle():
    model = Model(LearnerConfig(epsilon=0.05, stop_visits=0), "diffvar")
    rng = make_rng(5)
    aspects = ["a", "b", "c"]
    assert not model.converged()  # no edges yet: nothing learned, nothing to stop on
    for step in range(400):
        s, s2 = rng.choice(aspects, 2)
        model.update(str(s), "ORBIT", [rng.normal(0.3, 0.05)], str(s2), step)
        assert model.converged() == all(f < 0.05 for f in model.q.f.values())
    assert model.converged()


def test_stop_waits_for_every_visual_aspect_to_be_covered():
    # Every f is below epsilon after one consumed edge, but "b" was never acted from: the stop
    # waits until it has been, stop_visits times (a graph of a few consumed edges cannot stop).
    model = Model(LearnerConfig(epsilon=0.05, stop_visits=3, alpha=1.0, gamma=0.0), "novelty")
    model.update("a", "ORBIT", [0.1], "b", 0)
    model.q.f[("a", "ORBIT", "b")] = 0.0  # as if consumed
    model.q._hot = 0
    assert model.q.converged() and not model.converged()
    for step in range(1, 4):
        model.update("b", "ORBIT", [0.1], "b", step)
        model.q.f = {k: 0.0 for k in model.q.f}
        model.q._hot = 0
        assert model.converged() == (step >= 3 and model.atg.nodes["a"].visits >= 3)
    for step in range(4, 6):
        model.update("a", "ORBIT", [0.1], "a", step)
    model.q.f = {k: 0.0 for k in model.q.f}
    model.q._hot = 0
    assert model.converged()  # a: 3 visits, b: 3 visits
    assert not Model(LearnerConfig(stop_visits=1), "novelty").converged()


def test_imsl_learner_converges_on_the_stationary_stand_in():
    learner = Learner(LearnerConfig(), reward="diffvar", seed=0)
    aspect, env = make_standin(0)
    turns = 0
    for _ in closed_loop(learner, env, aspect, 10_000):
        turns += 1
        if learner.converged():
            break
    assert learner.converged() and turns < 10_000
    assert max(learner.model.q.f.values()) < learner.config.epsilon
    assert not Learner(LearnerConfig()).converged()  # a fresh learner has everything to learn


def test_value_update_reads_only_the_out_edges_of_the_next_aspect(monkeypatch):
    model = Model(LearnerConfig(), "diffvar")
    for i in range(50):
        model.update(f"x{i}", "ORBIT", [0.0], f"x{i + 1}", i)
    read = []
    best = model.q.best

    def counting_best(edges):
        edges = list(edges)
        read.append(len(edges))
        return best(edges)

    monkeypatch.setattr(model.q, "best", counting_best)
    model.update("x3", "ORBIT", [0.0], "x4", 99)
    assert read == [1]  # the out-degree of x4, not the 50 edges of the graph
