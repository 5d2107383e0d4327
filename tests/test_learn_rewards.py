"""Reward functions: range, the new-edge rule, the paper's formula, the registry."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from learn import REWARDS, LearnerConfig, Model, get_reward
from learn._actions import action_spaces
from learn._atg import Edge, Observed

SPACES = action_spaces()


def _psd(dim):
    return arrays(float, (dim, dim), elements=st.floats(-3, 3)).map(lambda a: a @ a.T)


def _observed(new_edge, new_node, n, before, after, action):
    space = SPACES[action]
    prior = space.prior_cov(0.1)
    edge = Edge(("s", action, "t"), space, prior, 0)
    for _ in range(n):
        edge.push(np.zeros(space.dim))
    return Observed(edge, new_edge, new_node, before, after, prior)


@settings(max_examples=150, deadline=None)
@given(
    st.sampled_from(list(REWARDS)),
    st.sampled_from(["ORBIT", "GRASP", "RELEASE"]).flatmap(
        lambda a: st.tuples(st.just(a), _psd(SPACES[a].dim), _psd(SPACES[a].dim))
    ),
    st.integers(1, 500),
    st.booleans(),
    st.booleans(),
)
def test_rewards_are_in_unit_interval_and_one_when_new(name, sigmas, n, new_edge, new_node):
    action, before, after = sigmas
    r = get_reward(name)(_observed(new_edge, new_node, n, before, after, action))
    assert 0.0 <= r <= 1.0 and math.isfinite(r)
    if new_edge or new_node:
        assert r == 1.0


def test_diffvar_is_the_capped_difference_of_spectral_norms():
    before = np.diag([0.04, 0.01, 0.0])
    after = np.diag([0.01, 0.03, 0.0])
    obs = _observed(False, False, 3, before, after, "GRASP")
    assert get_reward("diffvar")(obs) == pytest.approx(0.01)
    big = _observed(False, False, 3, np.eye(3) * 0.1, np.eye(3) * 5.0, "GRASP")
    assert get_reward("diffvar")(big) == 1.0


def test_each_reward_gives_one_for_the_first_experience_and_less_later():
    for name in REWARDS:
        model = Model(LearnerConfig(), name)
        assert model.update("a", "ORBIT", [0.5], "b", 0).reward == 1.0
        assert model.update("a", "ORBIT", [0.6], "b", 1).reward < 1.0
        assert model.update("a", "ORBIT", [0.6], "c", 2).reward == 1.0  # new edge
        assert model.update("c", "ORBIT", [0.6], "d", 3).reward == 1.0  # new node


def test_unknown_reward_lists_the_known_ones():
    with pytest.raises(ValueError, match="diffvar, novelty, infogain"):
        get_reward("curiosity")
