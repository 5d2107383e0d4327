"""The ATG as a forward model (learn.predict) and its held-out scores (analyze.forward_model),
on hand-made graphs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analyze.forward_model import grasp_queries, orbit_queries, score
from analyze.offline_world import GraspRecord, WorldData
from learn import OutEdge, predict
from learn._actions import ORBIT, action_spaces
from learn._atg import ATG

PRIOR = ORBIT.prior_cov(0.1)
SPACES = action_spaces()


def _edge(target, n, mu, var):
    return OutEdge(target, n, np.array([mu]), np.array([[var]]))


def test_prediction_is_a_distribution_with_the_floor():
    edges = [_edge("A", 5, 0.0, 0.1), _edge("B", 5, 1.5, 0.1)]
    p = predict(edges, np.array([[0.0], [1.5], [0.75]]), ORBIT, PRIOR, ["A", "B", "C"], 0.03)
    np.testing.assert_allclose(p.sum(axis=1), 1.0)
    assert p[0, 0] > 0.9 and p[1, 1] > 0.9  # each edge owns its own mean
    assert p[2, 0] == pytest.approx(p[2, 1])  # half-way: a toss-up
    # The unseen outcome C gets exactly the floor's share, floor / K.
    np.testing.assert_allclose(p[:, 2], 0.03 / 3)
    # No edge at all: uniform.
    np.testing.assert_allclose(predict([], np.zeros((2, 1)), ORBIT, PRIOR, ["A", "B"]), 0.5)


def test_counts_weigh_the_edges():
    rho = np.array([[0.5]])
    even = predict([_edge("A", 1, 0.0, 1.0), _edge("B", 1, 1.0, 1.0)], rho, ORBIT, PRIOR, "AB")
    heavy = predict([_edge("A", 9, 0.0, 1.0), _edge("B", 1, 1.0, 1.0)], rho, ORBIT, PRIOR, "AB")
    assert heavy[0, 0] > even[0, 0]


def test_wrap_around_at_pi():
    # An edge at +3.1 rad and one at 0: theta = -3.1 is 0.08 rad from the first on the circle.
    edges = [_edge("far", 4, 3.1, 0.05), _edge("near", 4, 0.0, 0.05)]
    p = predict(edges, np.array([[-3.1], [3.1]]), ORBIT, PRIOR, ["far", "near"])
    assert p[0, 0] > 0.98
    np.testing.assert_allclose(p[0], p[1], atol=1e-9)  # same distance either side of pi


def _two_region_world() -> WorldData:
    # Half the circle is aspect A, half B; two grid grasps from A, one holds.
    n = 90
    phi = np.arange(n) * 2 * math.pi / n - math.pi
    grasps = (
        GraspRecord(0.0, "A", (0.0, 0.0, 0.0), "A | grasp", "A"),
        GraspRecord(0.0, "A", (0.08, 0.04, 0.15), "A", ""),
    )
    return WorldData(phi, tuple(["A"] * (n // 2) + ["B"] * (n // 2)), grasps)


def _learn_dense(data: WorldData, thetas: int, drop: tuple | None = None) -> ATG:
    """An ATG fed every (start, theta) pair of the map: the truth's own samples."""
    atg = ATG(SPACES, 0.1)
    n = len(data.aspects)
    for i, s in enumerate(data.aspects):
        for j in range(thetas):
            k = round(j * n / thetas)
            s2 = data.aspects[(i + k) % n]
            if drop == (s, s2):
                continue
            theta = ((j * 2 * math.pi / thetas) + math.pi) % (2 * math.pi) - math.pi
            atg.observe(s, "ORBIT", np.array([theta]), s2, 0)
    return atg


def test_truth_scores_its_own_likelihood_and_the_kl_identity_holds():
    data = _two_region_world()
    queries = orbit_queries(data, thetas=45)
    dense = score(_learn_dense(data, 45), queries, 0.1)
    sparse_atg = ATG(SPACES, 0.1)
    sparse_atg.observe("A", "ORBIT", np.array([0.3]), "A", 0)
    sparse_atg.observe("A", "ORBIT", np.array([2.0]), "B", 1)
    sparse = score(sparse_atg, queries, 0.1)
    assert dense.log_likelihood > sparse.log_likelihood and dense.kl < sparse.kl
    assert dense.kl >= 0.0 and sparse.kl >= 0.0
    # log-likelihood + KL = sum_w p_true log p_true (minus the truth's entropy), for any model.
    neg_entropy = sum(
        float(w @ np.where(p > 0, p * np.log(np.where(p > 0, p, 1.0)), 0.0).sum(axis=1))
        for _, p, w in queries.by_aspect.values()
    )
    for got in (dense, sparse):
        assert got.log_likelihood + got.kl == pytest.approx(neg_entropy, abs=1e-9)


def test_a_missing_edge_is_penalised_by_the_floor():
    data = _two_region_world()
    queries = orbit_queries(data, thetas=45)
    full = score(_learn_dense(data, 45), queries, 0.1, floor=0.01)
    holed = score(_learn_dense(data, 45, drop=("A", "B")), queries, 0.1, floor=0.01)
    assert holed.log_likelihood < full.log_likelihood - 0.5
    # Every held-out A -> B transition now scores exactly log(floor / K).
    atg = _learn_dense(data, 45, drop=("A", "B"))
    from learn import out_edges

    p = predict(out_edges(atg, "A", "ORBIT"), np.array([[math.pi - 0.01]]), ORBIT, PRIOR, "AB")
    assert p[0, 1] == pytest.approx(0.01 / 2)


def test_grasp_queries_from_the_grid():
    data = _two_region_world()
    queries = grasp_queries(data)
    assert queries.action == "GRASP" and set(queries.by_aspect) == {"A"}
    atg = ATG(SPACES, 0.1)
    for g in data.grasps:
        atg.observe(g.aspect_from, "GRASP", np.array(g.rho), g.aspect_to, 0)
    got = score(atg, queries, 0.1)
    assert got.log_likelihood > math.log(0.5)  # better than a coin between the two outcomes
    assert grasp_queries(WorldData(data.phi, data.aspects, ())) is None
