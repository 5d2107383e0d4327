"""The forward-model limits study (lab.forward_limits) on a hand-made offline world.

The world is the stand-in's geometry (8 aspects, 50 and 40 degree sectors) behind the offline
world, so nothing here needs a simulator or a ground-truth build.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from analyze.scores.forward_model import orbit_queries, score
from analyze.truth.offline_world import OfflineWorld, WorldData
from bench.standin import ASPECTS, aspect_index
from lab.forward_limits import designed_model, estimator_ll, truth_edges
from learn._coverage import Coverage

PHI = np.arange(180) * 2 * math.pi / 180 - math.pi
WORLD = WorldData(PHI, tuple(ASPECTS[i] for i in aspect_index(PHI)), ())
QUERIES = orbit_queries(WORLD, 90)


def test_start_in_draws_inside_the_aspect_and_names_an_unknown_one():
    env = OfflineWorld(WORLD, 0)
    for aspect in ASPECTS:
        assert all(env.aspect_at(env.start_in(aspect)) == aspect for _ in range(20))
    with pytest.raises(ValueError, match="no map angle sees 'nowhere'"):
        env.start_in("nowhere")


def test_designs_are_deterministic_and_spend_each_aspect_its_share():
    a = designed_model(WORLD, 3, 200, "stratified")
    b = designed_model(WORLD, 3, 200, "stratified")
    assert {k: e.rhos for k, e in a.atg.edges.items()}.keys() == b.atg.edges.keys()
    for key, edge in a.atg.edges.items():
        assert np.array_equal(np.array(edge.rhos), np.array(b.atg.edges[key].rhos))
    share = {s: np.mean(np.array(WORLD.aspects) == s) for s in ASPECTS}
    for s in ASPECTS:
        assert a.atg.nodes[s].visits == math.floor(share[s] * 200)
    # The stratified design spends exactly the learner's own coverage sequence, in order.
    s = ASPECTS[0]
    coverage = Coverage(3, a.spaces, 16, "sobol")
    expected = sorted(float(coverage.next(s, "ORBIT")[0]) for _ in range(a.atg.nodes[s].visits))
    got = sorted(float(r[0]) for e in a.atg.out[s] for r in e.rhos)
    assert np.allclose(got, expected)


def test_plug_in_estimator_is_exactly_the_scored_model():
    atg = designed_model(WORLD, 1, 120, "uniform i.i.d.").atg
    assert estimator_ll(atg, QUERIES, "plug-in (scored)") == pytest.approx(
        score(atg, QUERIES).log_likelihood, abs=1e-12
    )


def test_the_truths_variances_beat_few_samples_plug_in_fits():
    # With ~2 samples per edge the sample variance is the weak part of the fit (docs/learner.md):
    # the truth's variance on every learned edge must score better than the plug-in one.
    atg = designed_model(WORLD, 2, 120, "stratified").atg
    truth_var = truth_edges(WORLD, 180)
    assert len(truth_var) == 64
    plug_in = estimator_ll(atg, QUERIES, "plug-in (scored)")
    assert estimator_ll(atg, QUERIES, "oracle Sigma", truth_var) > plug_in + 0.05


def test_offline_study_scores_the_forward_model_and_carries_a_stopped_model_forward():
    from types import SimpleNamespace

    from bench.standin import ground_truth
    from lab.offline_study import FORWARD_EVERY, run_orbit
    from learn import LearnerConfig

    truth = SimpleNamespace(orbit=ground_truth(180))
    # A coarse epsilon lets Algorithm 1 stop well inside the 500 scored actions (at 305 here).
    queries = orbit_queries(WORLD, 30)  # a coarse grid keeps the ten scorings cheap
    out = run_orbit(WORLD, truth, LearnerConfig(epsilon=0.1), "meanvar", 0, queries)
    assert out.stop is not None and out.stop < 450
    assert np.all(np.isfinite(out.ll)) and len(out.ll) == 500 // FORWARD_EVERY
    after = out.ll[out.stop // FORWARD_EVERY :]
    assert np.all(after == after[0])  # the stopped model's score, carried forward
    assert out.ll[0] < out.ll[out.stop // FORWARD_EVERY - 1]  # and it improved before


def test_offline_study_names_an_unknown_variant(tmp_path, capsys):
    from lab.__main__ import main

    out = tmp_path / "rules.md"
    assert main(["offline", "--variants", "nope", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "'nope'" in err and not out.exists()


def test_offline_study_names_the_rare_holds_and_counts_what_is_missing():
    from analyze.truth.offline_world import GraspRecord, WorldData
    from lab.offline_study import GraspOutcome, _grasp_table, rare_holds

    def record(view, held):
        return GraspRecord(0.0, view, (0.0, 0.0, 0.0), f"{view} | grasp" if held else view, "")

    # "A B" holds in 1 of 20 grid grasps (rare), "A" in 10 of 20 (common).
    grasps = [record("A B", i == 0) for i in range(20)] + [record("A", i < 10) for i in range(20)]
    data = WorldData(np.zeros(1), ("A",), tuple(grasps))
    edges = [
        ("A", "GRASP", "A"),
        ("A", "GRASP", "A | grasp"),
        ("A | grasp", "RELEASE", "A"),
        ("A B", "GRASP", "A B"),
        ("A B", "GRASP", "A B | grasp"),
        ("A B | grasp", "RELEASE", "A B"),
        ("A", "ORBIT", "A B"),
    ]
    rare = rare_holds(data, edges)
    assert rare == {("A B", "GRASP", "A B | grasp"), ("A B | grasp", "RELEASE", "A B")}
    outs = [
        GraspOutcome((), 0.1),  # complete
        GraspOutcome(tuple(sorted(rare)), 0.1),  # only the rare holds missing
        GraspOutcome((("A", "GRASP", "A"),), 0.2),  # a failed grasp missing
        GraspOutcome((("A", "ORBIT", "A B"), ("A B", "GRASP", "A B")), 0.2),
    ]
    table = _grasp_table({"v": outs}, rare, len(edges))
    row = table.splitlines()[-1].split(" | ")
    # all 7, all but the rare, missing a failed GRASP, missing an ORBIT edge, mean missed
    assert row[1:6] == ["1", "2", "2", "1", "0.75"]
