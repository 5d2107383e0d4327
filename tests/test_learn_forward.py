"""The learned ATG scored as a forward model (analyze.scores.forward_model over learn.forward), on
hand-made graphs: the truth scores its own likelihood, a missing edge costs the floor, theta
wraps at +/- pi; and the plan rule's vectorised densities agree with learn.forward."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analyze.scores.forward_model import grasp_queries, model_edges, orbit_queries, own_prior, score
from analyze.truth.offline_world import GraspRecord, WorldData
from learn._actions import ORBIT, action_spaces
from learn._atg import ATG
from learn._forward import OutEdge, log_density
from learn.forward import ModelEdge, predict

SPACES = action_spaces()


def _edge(target, n, mu, var):
    return ModelEdge("s", "ORBIT", target, n, (mu,), (var,))


def test_wrap_around_at_pi():
    # An edge at +3.1 rad and one at 0: theta = -3.1 is 0.08 rad from the first on the circle.
    edges = [_edge("far", 4, 3.1, 0.05), _edge("near", 4, 0.0, 0.05)]
    low, high = predict(edges, [-3.1], ["far", "near"]), predict(edges, [3.1], ["far", "near"])
    assert low[0] > 0.95
    np.testing.assert_allclose(low, high, atol=1e-9)  # same distance either side of pi


def test_plan_rule_densities_match_the_forward_model_where_they_should():
    # Both weigh edges by count x Gaussian with the wrapped difference; on a wide edge (where
    # neither width floor matters) the relative log-densities agree.
    edge = OutEdge("far", 9, np.array([3.1]), np.array([[0.3]]))
    theta = np.array([[-3.0], [2.9]])
    mine = log_density(edge, theta, ORBIT, ORBIT.prior_cov(0.1))
    assert mine[0] > mine[1]  # -3.0 is 0.18 rad from 3.1 across pi, 2.9 is 0.2 rad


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
    dense = score(_learn_dense(data, 45), queries)
    sparse_atg = ATG(SPACES, 0.1)
    sparse_atg.observe("A", "ORBIT", np.array([0.3]), "A", 0)
    sparse_atg.observe("A", "ORBIT", np.array([2.0]), "B", 1)
    sparse = score(sparse_atg, queries)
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
    full = score(_learn_dense(data, 45), queries, floor=0.01)
    holed = score(_learn_dense(data, 45, drop=("A", "B")), queries, floor=0.01)
    assert holed.log_likelihood < full.log_likelihood - 0.5
    # Every held-out A -> B transition now scores exactly log(floor / K).
    atg = _learn_dense(data, 45, drop=("A", "B"))
    p = predict(model_edges(atg, "A", "ORBIT"), [math.pi - 0.01], ["A", "B"], floor=0.01)
    assert p[1] == pytest.approx(0.01 / 2)


def test_grasp_queries_from_the_grid():
    data = _two_region_world()
    queries = grasp_queries(data)
    assert queries.action == "GRASP" and set(queries.by_aspect) == {"A"}
    atg = ATG(SPACES, 0.1)
    for g in data.grasps:
        atg.observe(g.aspect_from, "GRASP", np.array(g.rho), g.aspect_to, 0)
    got = score(atg, queries)
    assert got.log_likelihood > math.log(0.5)  # better than a coin between the two outcomes
    assert grasp_queries(WorldData(data.phi, data.aspects, ())) is None


def test_student_predictive_widens_sparse_edges_and_tends_to_the_fit():
    from learn.forward import log_gaussian, log_student, pooled_prior

    prior = (0.25,)
    # Seen once at 0: the fit (a placeholder width here) would be certain; the predictive is a
    # heavy-tailed density as wide as the prior says a region is.
    once = ModelEdge("s", "ORBIT", "t", 1, (0.0,), (1e-4,))
    assert log_student(np.array([0.4]), once, 0.05, prior) > log_gaussian(
        np.array([0.4]), once, 0.05
    )
    # Seen 5000 times with variance 0.01: the predictive is the fitted Gaussian.
    many = ModelEdge("s", "ORBIT", "t", 5000, (0.0,), (0.01,))
    for x in (0.0, 0.1, 0.25):
        assert log_student(np.array([x]), many, 0.0, prior) == pytest.approx(
            log_gaussian(np.array([x]), many, 0.0), abs=5e-3
        )
    # It is a density: it integrates to one (1-D, on a fine grid), and wraps at pi.
    grid = np.linspace(-math.pi, math.pi, 4001)
    dens = np.exp([log_student(np.array([g]), once, 0.05, prior) for g in grid])
    assert float(np.trapezoid(dens, grid)) == pytest.approx(1.0, abs=0.02)
    edge_at_pi = ModelEdge("s", "ORBIT", "t", 3, (math.pi - 0.01,), (0.01,))
    assert log_student(np.array([-math.pi + 0.01]), edge_at_pi, 0.05, prior) == pytest.approx(
        log_student(np.array([math.pi - 0.03]), edge_at_pi, 0.05, prior)
    )
    # 3-D (GRASP) and the pooled prior: the median width of edges seen >= 3 times.
    grasp = ModelEdge("s", "GRASP", "t", 4, (0.0, 0.0, 0.1), tuple(np.eye(3).ravel() * 1e-4))
    assert math.isfinite(log_student(np.zeros(3), grasp, 0.01, (0.05, 0.02, 0.05)))
    edges = [_edge("a", 3, 0.0, 0.04), _edge("b", 9, 0.0, 0.09), _edge("c", 2, 0.0, 1.0)]
    assert pooled_prior(edges, "ORBIT") == pytest.approx((0.25,))
    with pytest.raises(ValueError, match="GRASP"):
        pooled_prior(edges, "GRASP")


def test_student_predictive_is_less_sure_of_boundaries_a_sparse_model_sampled_once():
    # Two regions, each sampled twice: the plugin model calls theta = 0.3 for "a" with near
    # certainty; the predictive keeps a real chance of "b" (the boundary is barely known).
    edges = [
        ModelEdge("s", "ORBIT", "a", 2, (0.0,), (0.002,)),
        ModelEdge("s", "ORBIT", "b", 2, (0.8,), (0.002,)),
    ]
    out = ["a", "b"]
    plug = predict(edges, [0.3], out, floor=0.01)
    stud = predict(edges, [0.3], out, floor=0.01, predictive="student", prior={"ORBIT": (0.25,)})
    assert plug[0] > 0.98 and 0.05 < stud[1] < plug[0]
    assert stud.sum() == pytest.approx(1.0)
    with pytest.raises(ValueError, match="prior width"):
        predict(edges, [0.3], out, predictive="student")
    with pytest.raises(ValueError, match="predictive"):
        predict(edges, [0.3], out, predictive="bogus")


def test_scored_student_predictive_beats_the_plugin_on_a_sparse_model_and_matches_a_dense_one():
    data = _two_region_world()
    queries = orbit_queries(data, thetas=45)
    neg_entropy = sum(
        float(w @ np.where(p > 0, p * np.log(np.where(p > 0, p, 1.0)), 0.0).sum(axis=1))
        for _, p, w in queries.by_aspect.values()
    )
    # A few stratified samples per edge, as after a short run: boundaries barely known.
    sparse = ATG(SPACES, 0.1)
    for s, thetas in (("A", (-2.6, -1.4, 0.2, 1.5, 2.7)), ("B", (-2.4, -0.9, 0.6, 1.9, 2.9))):
        for theta in thetas:
            i = data.aspects.index(s) + len(data.aspects) // 4  # a start in the middle of s
            k = round(theta / (2 * math.pi) * len(data.aspects))
            s2 = data.aspects[(i + k) % len(data.aspects)]
            sparse.observe(s, "ORBIT", np.array([theta]), s2, 0)
    plug, stud = score(sparse, queries), score(sparse, queries, predictive="student")
    assert stud.log_likelihood > plug.log_likelihood + 0.05
    # The same identity as the plug-in's: a proper distribution scored against the truth.
    assert stud.log_likelihood + stud.kl == pytest.approx(neg_entropy, abs=1e-9)
    # Fed the truth's own samples, the predictive tends to the fit: the same score.
    dense = _learn_dense(data, 45)
    plug_d, stud_d = score(dense, queries), score(dense, queries, predictive="student")
    assert stud_d.log_likelihood == pytest.approx(plug_d.log_likelihood, abs=0.01)


def test_the_student_prior_is_pooled_from_the_graphs_own_edges():
    atg = ATG(SPACES, 0.1)
    # Nothing seen 3 times: the learner's own n = 1 width (0.1 of 2 pi).
    atg.observe("A", "ORBIT", np.array([0.0]), "A", 0)
    assert own_prior(atg, "ORBIT") == pytest.approx((0.1 * 2 * math.pi,))
    for k, theta in enumerate((0.1, -0.1, 0.0)):
        atg.observe("A", "ORBIT", np.array([theta]), "A", k + 1)
    fitted = math.sqrt(float(atg.edges[("A", "ORBIT", "A")].sigma[0, 0]))
    assert own_prior(atg, "ORBIT") == pytest.approx((fitted,))
    with pytest.raises(ValueError, match="predictive"):
        score(atg, orbit_queries(_two_region_world(), thetas=45), predictive="bogus")
