"""Belief over (object, aspect) on hand-made models: prediction, correction, floors, info gain."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analyze.belief import (
    UNKNOWN,
    BeliefConfig,
    Library,
    choose,
    correct,
    expected_info_gain,
    initial_belief,
    object_marginal,
    predict_belief,
    surprise,
)
from learn.forward import ModelEdge, predict

CFG = BeliefConfig()


def _orbit(s: str, s2: str, mu: float, n: int = 20, var: float = 1e-4) -> ModelEdge:
    return ModelEdge(s, "ORBIT", s2, n, (mu,), (var,))


def _pair() -> Library:
    """A and B agree for theta = +1 (s0 -> s1) and disagree for theta = -1 (s2 vs s3)."""
    a = (("s0", "s1", "s2"), (_orbit("s0", "s1", 1.0), _orbit("s0", "s2", -1.0)))
    b = (("s0", "s1", "s3"), (_orbit("s0", "s1", 1.0), _orbit("s0", "s3", -1.0)))
    return Library.build({"A": a, "B": b})


def test_predict_is_a_distribution_with_a_floor() -> None:
    edges = [_orbit("s0", "s1", 1.0), _orbit("s0", "s2", -1.0)]
    outcomes = ("s0", "s1", "s2", UNKNOWN)
    p = predict(edges, (1.0,), outcomes, floor=0.02)
    assert p.sum() == pytest.approx(1.0) and p.min() >= 0.02 / 4
    assert p[1] == pytest.approx(0.98 + 0.005, abs=1e-9)
    # Angles wrap: theta = -pi + 0.01 is 0.02 from an edge at pi - 0.01.
    wrapped = predict([_orbit("s0", "s1", math.pi - 0.01)], (-math.pi + 0.01,), outcomes, 0.02)
    assert wrapped[1] > 0.98
    # No out-edge: uniform (the model knows nothing).
    np.testing.assert_allclose(predict([], (0.0,), outcomes), 0.25)


def test_a_certain_transition_moves_all_mass() -> None:
    lib = _pair()
    b = np.zeros((2, len(lib.vocab)))
    b[:, lib.vocab.index("s0")] = 0.5  # certainly in s0, either object
    after = predict_belief(b, lib, "ORBIT", (1.0,), CFG)
    s1 = lib.vocab.index("s1")
    assert after[:, s1].sum() >= 1.0 - CFG.floor
    assert after.sum() == pytest.approx(1.0)
    # Both models agree on it, so observing s1 tells nothing about the object.
    post, evidence = correct(after, lib, "s1", CFG)
    np.testing.assert_allclose(object_marginal(post), [0.5, 0.5], atol=1e-6)
    assert evidence > 0.9


def test_an_impossible_transition_removes_the_object() -> None:
    lib = _pair()
    b, _ = initial_belief(lib, "s0", CFG)
    post, _ = correct(predict_belief(b, lib, "ORBIT", (-1.0,), CFG), lib, "s2", CFG)
    p = object_marginal(post)
    assert p[0] > 0.95 and p[1] < 0.05  # s2 is impossible under B (only its floor)
    assert post.sum() == pytest.approx(1.0)


def test_floor_prevents_zeros_and_nan_over_many_contradictions() -> None:
    lib = _pair()
    b, _ = initial_belief(lib, "s0", CFG)
    for _ in range(300):  # B keeps predicting s3; s2 is seen every time
        b, _ = correct(predict_belief(b, lib, "ORBIT", (-1.0,), CFG), lib, "s2", CFG)
        assert np.all(np.isfinite(b)) and b.min() > 0.0
        assert b.sum() == pytest.approx(1.0)
        b, _ = correct(predict_belief(b, lib, "ORBIT", (1.0,), CFG), lib, "s0", CFG)
    # An aspect no model has seen is UNKNOWN, and still never divides by zero.
    b, evidence = correct(b, lib, "never-seen", CFG)
    assert np.all(np.isfinite(b)) and evidence > 0 and b.sum() == pytest.approx(1.0)


def test_expected_information_gain_picks_the_discriminating_action() -> None:
    lib = _pair()
    b, _ = initial_belief(lib, "s0", CFG)
    candidates = [("ORBIT", (1.0,)), ("ORBIT", (0.0,)), ("ORBIT", (-1.0,))]
    best, gains = choose(b, lib, candidates, CFG)
    assert best == 2
    assert gains[2] > 0.6 * math.log(2)  # close to the full bit between two objects
    assert gains[0] < 0.01
    # Once the object is known, nothing is left to gain.
    known, _ = correct(predict_belief(b, lib, "ORBIT", (-1.0,), CFG), lib, "s2", CFG)
    assert expected_info_gain(known, lib, "ORBIT", (-1.0,), CFG) < gains[2] / 5


def test_surprise_is_low_for_the_predicted_outcome_high_otherwise() -> None:
    lib = _pair()
    b, _ = initial_belief(lib, "s0", CFG)
    ok = surprise(b, lib, 0, "ORBIT", (-1.0,), "s2", CFG)
    bad = surprise(b, lib, 0, "ORBIT", (-1.0,), "s3", CFG)
    assert ok < -math.log(0.5) and bad > -math.log(0.05)


def test_bad_config_is_refused() -> None:
    with pytest.raises(ValueError, match="floor"):
        BeliefConfig(floor=0.0)
    with pytest.raises(ValueError, match="obs_error"):
        BeliefConfig(obs_error=1.0)


def test_object_filters_track_each_object_and_cusum_flags_the_other_one() -> None:
    from analyze.belief import cusum_update, filter_step, object_filters

    lib = _pair()
    f = object_filters(lib, "s0", CFG)
    np.testing.assert_allclose(f.sum(axis=1), 1.0)
    # Decided for A (index 0); then B's outcome s3 is seen: B explains it, A does not.
    stat = np.zeros(2)
    f, log_ev = filter_step(f, lib, "ORBIT", (-1.0,), "s3", CFG)
    stat = cusum_update(stat, log_ev, 0)
    assert log_ev[1] > math.log(0.9) and log_ev[0] < math.log(0.05)
    assert stat[0] == 0.0 and stat[1] > math.log(20.0)
    # B's filter is in s3; A's, which never saw s3, weighs it against a misread s2.
    assert f[1, lib.vocab.index("s3")] > 0.9 and f[0, lib.vocab.index("s3")] > 0.5
    np.testing.assert_allclose(f.sum(axis=1), 1.0)
    # Transitions both models predict leave the statistic where it is; ones that favour the
    # decided object pull it back, never below zero.
    f, log_ev = filter_step(f, lib, "ORBIT", (1.0,), "s1", CFG)
    same = cusum_update(stat, log_ev, 0)
    assert same[1] == pytest.approx(stat[1], abs=0.2)
    assert cusum_update(np.array([0.0, 0.5]), np.array([0.0, -3.0]), 0)[1] == 0.0
    # A model that keeps being contradicted never sends the filters to NaN or zero.
    for _ in range(200):
        f, log_ev = filter_step(f, lib, "ORBIT", (-1.0,), "never-seen", CFG)
        assert np.all(np.isfinite(f)) and f.min() > 0 and np.all(np.isfinite(log_ev))


def test_student_belief_is_less_sure_after_one_boundary_observation() -> None:
    # Sparse models (each edge seen twice) whose regions differ a little: after one transition
    # at the boundary the plugin belief is near certain, the predictive one is not.
    def model(mid: float):
        edges = (
            ModelEdge("s0", "ORBIT", "s1", 2, (mid - 0.4,), (0.002,)),
            ModelEdge("s0", "ORBIT", "s2", 2, (mid + 0.4,), (0.002,)),
        )
        return (("s0", "s1", "s2"), edges)

    lib = Library.build({"A": model(0.0), "B": model(0.15)})
    out = {}
    for kind in ("plugin", "student"):
        cfg = BeliefConfig(predictive=kind)
        b, _ = initial_belief(lib, "s0", cfg)
        b, _ = correct(predict_belief(b, lib, "ORBIT", (0.05,), cfg), lib, "s2", cfg)
        out[kind] = object_marginal(b)[0]
    assert out["plugin"] > 0.95 and 0.5 < out["student"] < 0.9
    with pytest.raises(ValueError, match="predictive"):
        BeliefConfig(predictive="t")
