"""analyze.scores.model_error: mean circular error of ORBIT edge means, pi per undiscovered edge."""

import math

import pytest

from analyze.scores.model_error import model_error

TRUTH = {("a", "b"): 0.5, ("b", "a"): -0.5, ("a", "a"): 0.0, ("b", "b"): math.pi - 0.1}


def test_identical_models_have_zero_error():
    assert model_error(dict(TRUTH), TRUTH) == pytest.approx(0.0, abs=1e-12)


def test_a_missing_edge_costs_pi_over_the_number_of_edges():
    learned = {k: v for k, v in TRUTH.items() if k != ("b", "a")}
    assert model_error(learned, TRUTH) == pytest.approx(math.pi / len(TRUTH))


def test_differences_wrap_around_the_circle():
    truth = {("a", "b"): -math.pi + 0.01}
    assert model_error({("a", "b"): math.pi - 0.01}, truth) == pytest.approx(0.02)
    assert model_error({("a", "b"): 3 * math.pi - 0.01}, truth) == pytest.approx(0.02)


def test_edges_outside_the_truth_are_ignored_and_empty_truth_is_an_error():
    assert model_error({**TRUTH, ("a", "c"): 1.0}, TRUTH) == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError):
        model_error(TRUTH, {})
