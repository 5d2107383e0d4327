"""The Dirichlet count predictive (learn.forward, counts="dirichlet") on hand-made models:
few counts give a flatter predictive, many give the plug-in ratio, it sums to one, never NaN,
and the belief built on it is less sure of a model that has seen an outcome a handful of times."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, stats

from analyze.belief import BeliefConfig, Library, correct, initial_belief, object_marginal
from analyze.belief import predict_belief as belief_step
from learn.forward import ModelEdge, dirichlet_shares, predict

OUT = ("s", "held", "b", "c", "?")


def _grasp(target: str, n: int, mu=(0.0, 0.0, 0.0), var: float = 1e-3) -> ModelEdge:
    sigma = tuple(float(v) for v in (np.eye(3) * var).reshape(-1))
    return ModelEdge("s", "GRASP", target, n, tuple(mu), sigma)


def _orbit(target: str, n: int, mu: float, var: float = 0.01) -> ModelEdge:
    return ModelEdge("s", "ORBIT", target, n, (mu,), (var,))


def _entropy(p: np.ndarray) -> float:
    return float(-(p * np.log(p)).sum())


def test_equal_densities_give_the_dirichlet_mean_and_unequal_ones_the_beta_integral() -> None:
    for conc in ([1.0, 3.0], [0.1, 0.1, 0.2], [3000.0, 2000.0], [57.25, 4.25, 0.25]):
        c = np.asarray(conc)
        np.testing.assert_allclose(dirichlet_shares(c, np.zeros(c.size)), c / c.sum(), rtol=1e-6)
    # Two outcomes: pi_a ~ Beta(ca, cb); E[pi_a wa / (pi_a wa + (1 - pi_a) wb)] by quadrature.
    for ca, cb, wa, wb in ((2.0, 1.0, 1.0, 0.1), (0.3, 5.0, 1.0, 1e-3), (40.0, 3.0, 0.2, 1.0)):
        exact = integrate.quad(
            lambda p, ca=ca, cb=cb, wa=wa, wb=wb: (
                stats.beta.pdf(p, ca, cb) * p * wa / (p * wa + (1 - p) * wb)
            ),
            0,
            1,
        )[0]
        got = dirichlet_shares([ca, cb], np.log([wa, wb]))
        assert got[0] == pytest.approx(exact, rel=1e-6)
        assert got.sum() == pytest.approx(1.0, abs=1e-9)
    # A group of m identical outcomes counts m times.
    grouped = dirichlet_shares([3.0, 0.5], [0.0, -1.0], [1, 4])
    flat = dirichlet_shares([3.0, 0.5, 0.5, 0.5, 0.5], [0.0, -1.0, -1.0, -1.0, -1.0])
    np.testing.assert_allclose(grouped, flat[:2], rtol=1e-9)
    with pytest.raises(ValueError, match="concentrations"):
        dirichlet_shares([0.0, 1.0], [0.0, 0.0])


def test_few_counts_flatter_than_the_plugin_ratio_many_counts_the_plugin_ratio() -> None:
    # RELEASE has no parameter, so every outcome's density is 1 and the predictive is the
    # Dirichlet mean: (n + A/K) / (N + A), A = 1 over K = 5 outcomes, N = 4.
    release = [
        ModelEdge("s", "RELEASE", "s", 3, (), ()),
        ModelEdge("s", "RELEASE", "held", 1, (), ()),
    ]
    p = predict(release, (), OUT, floor=0.02, counts="dirichlet")
    mean = np.array([3.2, 1.2, 0.2, 0.2, 0.2]) / 5.0
    np.testing.assert_allclose(p, 0.98 * mean + 0.02 / 5, rtol=1e-6)
    # Over a support (the object's own aspects): outcomes outside it keep only the floor.
    own = predict(release, (), OUT, floor=0.02, counts="dirichlet", support=("s", "held", "?"))
    mean = np.array([3 + 1 / 3, 1 + 1 / 3, 0.0, 0.0, 1 / 3]) / 5.0
    np.testing.assert_allclose(own, 0.98 * mean + 0.02 / 5, rtol=1e-6)
    # GRASP: the seen outcomes' densities (sharp edges at rho) outweigh the box-uniform density
    # of the unseen ones, but the predictive is still flatter than the plug-in ratio.
    few = [_grasp("s", 3), _grasp("held", 1)]
    plug = predict(few, (0.0, 0.0, 0.0), OUT, floor=0.02)
    diri = predict(few, (0.0, 0.0, 0.0), OUT, floor=0.02, counts="dirichlet")
    assert _entropy(diri) > _entropy(plug) + 0.05
    assert diri[0] < plug[0] and diri[2] > 2 * plug[2]  # unseen outcomes keep a real share
    many = [_grasp("s", 3000), _grasp("held", 1000)]
    np.testing.assert_allclose(
        predict(many, (0.0, 0.0, 0.0), OUT, counts="dirichlet"),
        predict(many, (0.0, 0.0, 0.0), OUT),
        atol=1e-3,
    )
    # ORBIT with distinct densities: the sharp boundary of 1 + 1 samples is softened, that of
    # 500 + 500 is not.
    for n, tol in ((1, None), (500, 2e-3)):
        edges = [_orbit("b", n, 0.0), _orbit("c", n, 0.6)]
        p = predict(edges, (0.15,), OUT, counts="dirichlet")
        q = predict(edges, (0.15,), OUT)
        if tol is None:
            assert p[2] < q[2] - 0.05 and p[0] > 5 * q[0]
        else:
            np.testing.assert_allclose(p, q, atol=tol)


def test_sums_to_one_and_no_nan_in_corner_cases() -> None:
    cases = [
        [],  # nothing known: uniform
        [_orbit("b", 1, 0.0, var=1e-8)],  # seen once, a placeholder-sharp width
        [_orbit("b", 1, 0.0), _orbit("b", 2, 3.0)],  # two edges into one outcome
        [_orbit("b", 4, 0.0), _orbit("zzz", 5, 0.0)],  # an outcome outside the vocabulary
        [_orbit("b", 4, 0.0, var=1e-12), _orbit("c", 2, 1.0, var=1e-12)],  # underflow at rho
        [ModelEdge("s", "RELEASE", "b", 2, (), ()), ModelEdge("s", "RELEASE", "c", 7, (), ())],
    ]
    for edges in cases:
        for rho in ((0.0,), (-math.pi,), (2.5,)):
            for predictive in ("plugin", "student"):
                p = predict(
                    edges,
                    rho if edges and edges[0].action != "RELEASE" else (),
                    OUT,
                    floor=0.02,
                    predictive=predictive,
                    prior={"ORBIT": (0.3,)},
                    counts="dirichlet",
                )
                assert np.isfinite(p).all() and p.sum() == pytest.approx(1.0)
                assert p.min() >= 0.02 / len(OUT) - 1e-15
    np.testing.assert_allclose(predict([], (0.0,), OUT, counts="dirichlet"), 1 / len(OUT))
    # Far from every sharp edge the model knows nothing there: the unseen outcomes get most.
    far = predict(cases[4], (2.5,), OUT, counts="dirichlet")
    assert far[0] > 0.15 and far[0] == pytest.approx(far[4])
    with pytest.raises(ValueError, match="counts"):
        predict([], (0.0,), OUT, counts="bogus")
    with pytest.raises(ValueError, match="concentration"):
        predict(cases[1], (0.0,), OUT, counts="dirichlet", concentration=0.0)


def test_dirichlet_belief_is_less_sure_of_a_few_grasps_and_as_sure_of_many() -> None:
    """Two objects whose grasps from s fail 3 of 4 and 1 of 4 times: three failures in a row
    convince the plug-in belief (27:1 odds) more than the Dirichlet one (3.2 : 1.2 per failure
    with A = 1 over K = 3 outcomes); with 300 of 400 against 100 of 400 both beliefs agree."""
    sure = {}
    for n_fail, n_held in ((3, 1), (300, 100)):
        lib = Library.build(
            {
                "A": (("s", "held"), (_grasp("s", n_fail), _grasp("held", n_held))),
                "B": (("s", "held"), (_grasp("s", n_held), _grasp("held", n_fail))),
            }
        )
        for counts in ("plugin", "dirichlet"):
            cfg = BeliefConfig(counts=counts, predictive="plugin")
            b, _ = initial_belief(lib, "s", cfg)
            for _ in range(3):
                b, _ = correct(belief_step(b, lib, "GRASP", (0.0, 0.0, 0.0), cfg), lib, "s", cfg)
                assert np.isfinite(b).all() and b.sum() == pytest.approx(1.0)
            sure[(n_fail, counts)] = float(object_marginal(b)[0])
    assert sure[(3, "plugin")] > 0.95
    assert sure[(3, "dirichlet")] < sure[(3, "plugin")] - 0.02
    assert sure[(300, "dirichlet")] == pytest.approx(sure[(300, "plugin")], abs=0.01)
    with pytest.raises(ValueError, match="counts"):
        BeliefConfig(counts="bogus")
