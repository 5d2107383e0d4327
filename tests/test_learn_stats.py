"""Running Gaussians against their batch fits, and the circular statistics of ORBIT's theta."""

import math

import numpy as np
import pytest
import scipy.stats
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from atglab.angles import circular_difference, circular_mean, wrap, wrap_scalar
from learn._actions import ORBIT, action_spaces
from learn._atg import ATG
from learn._gaussian import RunningCircular, RunningGaussian

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
angles = st.floats(-50.0, 50.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(0, 3).flatmap(
        lambda d: arrays(float, st.tuples(st.integers(2, 40), st.just(d)), elements=finite)
    )
)
def test_running_gaussian_equals_batch_fit(x):
    g = RunningGaussian(x.shape[1])
    for row in x:
        g.push(row)
    assert g.n == len(x)
    np.testing.assert_allclose(g.mean(), x.mean(axis=0), rtol=1e-9, atol=1e-9)
    batch = np.cov(x, rowvar=False, ddof=1).reshape(x.shape[1], x.shape[1])
    np.testing.assert_allclose(g.sample_cov(), batch, rtol=1e-7, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(arrays(float, st.integers(2, 40), elements=angles))
def test_running_circular_equals_scipy_batch_fit(theta):
    c = RunningCircular()
    for t in theta:
        c.push(np.array([t]))
    n = len(theta)
    r = np.hypot(np.cos(theta).sum(), np.sin(theta).sum()) / n
    assume(r > 1e-6)  # the mean direction of a vanishing resultant is arbitrary
    mean = scipy.stats.circmean(theta, low=-math.pi, high=math.pi)
    assert abs(circular_difference(c.mean()[0], mean)) < 1e-7
    var = 2.0 * scipy.stats.circvar(theta, low=-math.pi, high=math.pi) * n / (n - 1)
    assert c.sample_cov()[0, 0] == pytest.approx(var, rel=1e-7, abs=1e-12)


@settings(max_examples=80, deadline=None)
@given(arrays(float, st.integers(1, 30), elements=angles), angles)
def test_circular_mean_commutes_with_a_shift(theta, c):
    r = np.hypot(np.cos(theta).sum(), np.sin(theta).sum()) / len(theta)
    assume(r > 1e-3)
    shifted = circular_mean(theta + c)
    assert abs(circular_difference(shifted, circular_mean(theta) + c)) < 1e-6


@given(st.floats(-1e3, 1e3, allow_nan=False))
def test_wrap_is_half_open_and_agrees_with_scalar_version(x):
    w = float(wrap(x))
    assert -math.pi <= w < math.pi
    assert abs(circular_difference(w, x)) < 1e-9
    assert -math.pi <= wrap_scalar(x) < math.pi
    assert abs(circular_difference(wrap_scalar(x), w)) < 1e-9


def test_wrap_edges():
    assert float(wrap(math.pi)) == -math.pi
    assert float(wrap(-math.pi)) == -math.pi
    assert -math.pi <= float(wrap(-math.pi - 1e-17)) < math.pi
    assert -math.pi <= wrap_scalar(-math.pi - 1e-17) < math.pi


def test_theta_near_plus_and_minus_pi_is_one_cluster():
    atg = ATG(action_spaces(), prior_width=0.1)
    for theta in (math.pi - 0.01, -math.pi + 0.01, math.pi - 0.02, -math.pi + 0.02):
        atg.observe("a", "ORBIT", ORBIT.canonical(np.array([theta])), "b", 0)
    (edge,) = atg.edges.values()
    assert abs(circular_difference(edge.mu[0], math.pi)) < 1e-9
    assert edge.sigma[0, 0] < 1e-3  # two clusters at +/-pi would have a variance near pi^2


def test_edge_sigma_is_prior_for_one_sample_then_sample_covariance():
    spaces = action_spaces()
    atg = ATG(spaces, prior_width=0.1)
    obs = atg.observe("a", "GRASP", np.array([0.0, 0.0, 0.0]), "b", 0)
    np.testing.assert_array_equal(obs.sigma_before, spaces["GRASP"].prior_cov(0.1))
    np.testing.assert_array_equal(obs.sigma_after, spaces["GRASP"].prior_cov(0.1))
    obs = atg.observe("a", "GRASP", np.array([0.02, 0.0, 0.04]), "b", 1)
    np.testing.assert_allclose(obs.sigma_after, np.cov(np.array(obs.edge.rhos), rowvar=False))


def test_orientations_join_on_the_floor_only() -> None:
    """ORBIT may reach only its orientation's visual aspects: edges on the floor join aspects,
    LIFT and PLACE do not (a PLACE can turn the cube over, a lifted aspect follows several)."""
    atg = ATG(action_spaces(), 0.5)
    zero, none = np.zeros(1), np.empty(0)
    atg.observe("ARtag:0 ARtag:4", "ORBIT", zero, "ARtag:1 ARtag:4", 0)
    atg.observe("ARtag:1 ARtag:4", "GRASP", np.zeros(3), "ARtag:1 ARtag:4 | grasp", 1)
    atg.observe("ARtag:1 ARtag:4 | grasp", "LIFT", none, "ARtag:1 | grasp lifted", 2)
    atg.observe("ARtag:1 | grasp lifted", "PLACE", zero, "ARtag:4 ARtag:1", 3)
    assert atg.orientation_visual("ARtag:0 ARtag:4") == 2  # the held aspect is not visual
    assert atg.orientation_visual("ARtag:1 ARtag:4 | grasp") == 2
    assert atg.orientation_visual("ARtag:4 ARtag:1") == 1  # turned over: a new orientation
    atg.observe("ARtag:4 ARtag:1", "ORBIT", zero, "ARtag:4 ARtag:5 ARtag:1", 4)
    atg.observe("ARtag:4 ARtag:5 ARtag:1", "GRASP", np.zeros(3), "ARtag:4 ARtag:5 ARtag:1", 5)
    assert atg.orientation_visual("ARtag:4 ARtag:1") == 2
    assert atg.orientation_visual("ARtag:0 ARtag:4") == 2
    # A lift from the new orientation to the same lifted aspect joins nothing.
    atg.observe("ARtag:4 ARtag:5 ARtag:1", "GRASP", np.ones(3), "ARtag:4 ARtag:1 | grasp", 6)
    atg.observe("ARtag:4 ARtag:1 | grasp", "LIFT", none, "ARtag:1 | grasp lifted", 7)
    assert atg.orientation_visual("ARtag:0 ARtag:4") == 2
    assert atg.orientation_visual("ARtag:4 ARtag:1") == 2
