"""The aspect filters of objects without a ring (use.belief's forward models, run by
use.ring_belief) on hand-made models: prediction, correction, floors, info gain, CUSUM."""

from __future__ import annotations

import math

import numpy as np
import pytest

from learn.forward import ModelEdge, predict
from use import ring_belief as rb
from use.belief import UNKNOWN, BeliefConfig, Library, cusum_update

CFG = BeliefConfig()


def _orbit(s: str, s2: str, mu: float, n: int = 20, var: float = 1e-4) -> ModelEdge:
    return ModelEdge(s, "ORBIT", s2, n, (mu,), (var,))


def _pair() -> rb.RingLibrary:
    """A and B agree for theta = +1 (s0 -> s1) and disagree for theta = -1 (s2 vs s3); neither
    has a ring, so each keeps an aspect filter."""
    a = (("s0", "s1", "s2"), (_orbit("s0", "s1", 1.0), _orbit("s0", "s2", -1.0)))
    b = (("s0", "s1", "s3"), (_orbit("s0", "s1", 1.0), _orbit("s0", "s3", -1.0)))
    return rb.RingLibrary(Library.build({"A": a, "B": b}), (None, None))


def _in(rl: rb.RingLibrary, aspect: str) -> np.ndarray:
    f = np.zeros(len(rl.lib.vocab))
    f[rl.lib.vocab.index(aspect)] = 1.0
    return f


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
    rl = _pair()
    pred, zdist = rb.predict(rl, _in(rl, "s0"), 0, "ORBIT", (1.0,), CFG)
    s1 = rl.lib.vocab.index("s1")
    assert pred[s1] >= 1.0 - CFG.floor and pred.sum() == pytest.approx(1.0)
    assert zdist.sum() == pytest.approx(1.0)
    # Both models agree on it, so observing s1 tells nothing about the object.
    b = rb.RingBelief((_in(rl, "s0"), _in(rl, "s0")), np.array([0.5, 0.5]))
    after, log_ev = rb.step(rl, b, "ORBIT", (1.0,), "s1", CFG)
    np.testing.assert_allclose(after.weights, [0.5, 0.5], atol=1e-6)
    assert np.all(log_ev > math.log(0.9))


def test_an_impossible_transition_removes_the_object() -> None:
    rl = _pair()
    b, _ = rb.initial(rl, "s0", CFG)
    np.testing.assert_allclose(b.weights, [0.5, 0.5])
    after, _ = rb.step(rl, b, "ORBIT", (-1.0,), "s2", CFG)
    assert after.weights[0] > 0.95 and after.weights[1] < 0.05  # s2: only B's floor
    assert after.weights.sum() == pytest.approx(1.0)


def test_floor_prevents_zeros_and_nan_over_many_contradictions() -> None:
    rl = _pair()
    b, _ = rb.initial(rl, "s0", CFG)
    for _ in range(300):  # B keeps predicting s3; s2 is seen every time
        b, _ = rb.step(rl, b, "ORBIT", (-1.0,), "s2", CFG)
        assert np.all(np.isfinite(b.weights)) and b.weights.min() > 0.0
        assert b.weights.sum() == pytest.approx(1.0)
        b, _ = rb.step(rl, b, "ORBIT", (1.0,), "s0", CFG)
    # An aspect no model has seen is UNKNOWN, and still never divides by zero.
    b, log_ev = rb.step(rl, b, "ORBIT", (1.0,), "never-seen", CFG)
    assert np.all(np.isfinite(log_ev)) and b.weights.sum() == pytest.approx(1.0)
    for f in b.filters:
        assert np.all(np.isfinite(f)) and f.min() > 0 and f.sum() == pytest.approx(1.0)


def test_expected_information_gain_picks_the_discriminating_action() -> None:
    rl = _pair()
    b, _ = rb.initial(rl, "s0", CFG)
    candidates = [("ORBIT", (1.0,)), ("ORBIT", (0.0,)), ("ORBIT", (-1.0,))]
    best, gains = rb.choose(rl, b, candidates, CFG)
    assert best == 2
    assert gains[2] > 0.6 * math.log(2)  # close to the full bit between two objects
    assert gains[0] < 0.01
    # Once the object is known, nothing is left to gain.
    known, _ = rb.step(rl, b, "ORBIT", (-1.0,), "s2", CFG)
    assert rb.expected_info_gain(rl, known, "ORBIT", (-1.0,), CFG) < gains[2] / 5


def test_bad_config_is_refused() -> None:
    with pytest.raises(ValueError, match="floor"):
        BeliefConfig(floor=0.0)
    with pytest.raises(ValueError, match="obs_error"):
        BeliefConfig(obs_error=1.0)


def test_each_filter_tracks_its_object_and_cusum_flags_the_other_one() -> None:
    rl = _pair()
    b, _ = rb.initial(rl, "s0", CFG)
    # Decided for A (index 0); then B's outcome s3 is seen: B explains it, A does not (the
    # surprise -log p_A(z) is large).
    stat = np.zeros(2)
    b, log_ev = rb.step(rl, b, "ORBIT", (-1.0,), "s3", CFG)
    stat = cusum_update(stat, log_ev, 0)
    assert log_ev[1] > math.log(0.9) and -log_ev[0] > -math.log(0.05)
    assert stat[0] == 0.0 and stat[1] > math.log(20.0)
    # B's filter is in s3; A's, which never saw s3, weighs it against a misread s2.
    s3 = rl.lib.vocab.index("s3")
    assert b.filters[1][s3] > 0.9 and b.filters[0][s3] > 0.5
    # Transitions both models predict leave the statistic where it is; ones that favour the
    # decided object pull it back, never below zero.
    b, log_ev = rb.step(rl, b, "ORBIT", (1.0,), "s1", CFG)
    same = cusum_update(stat, log_ev, 0)
    assert same[1] == pytest.approx(stat[1], abs=0.2)
    assert cusum_update(np.array([0.0, 0.5]), np.array([0.0, -3.0]), 0)[1] == 0.0


def test_the_predictive_is_less_sure_after_one_boundary_observation() -> None:
    # Sparse models (each edge seen twice) whose regions differ a little: one transition at
    # the boundary is near proof under the fitted Gaussians, not under the posterior
    # predictive the belief uses.
    def model(mid: float):
        edges = (
            ModelEdge("s0", "ORBIT", "s1", 2, (mid - 0.4,), (0.002,)),
            ModelEdge("s0", "ORBIT", "s2", 2, (mid + 0.4,), (0.002,)),
        )
        return (("s0", "s1", "s2"), edges)

    lib = Library.build({"A": model(0.0), "B": model(0.15)})
    rl = rb.RingLibrary(lib, (None, None))
    b, _ = rb.initial(rl, "s0", CFG)
    b, _ = rb.step(rl, b, "ORBIT", (0.05,), "s2", CFG)
    assert 0.5 < b.weights[0] < 0.9
    out = lib.vocab
    plugin = [predict(lib.out[o][("s0", "ORBIT")], (0.05,), out)[out.index("s2")] for o in (0, 1)]
    assert plugin[0] / plugin[1] > 19.0  # the plug-in belief would pass 0.95 at once
