"""GRASP given the bearing: the smoothed bearing of a run's grasps (learn.ring), the kernel model
p(s' | phi, rho) (use.grasp_bearing) and the plan over where to stand (use.bearing_plan), on a
hand-made ring."""

from __future__ import annotations

import math

import numpy as np

from atglab.objects import get_object
from atglab.seeding import Stream, make_rng
from learn.forward import ModelEdge
from learn.library import GraspSample, ObjectModel, Provenance, load_model, write_model
from learn.ring import Ring, slip, smooth_bearings
from use.bearing_plan import BearingPlanner, view_reachable
from use.belief import BeliefConfig, Library
from use.goals import parse_goal
from use.grasp_bearing import BearingGrasp, BearingRings
from use.planner import with_release
from use.ring_belief import RingLibrary
from use.surprise import GRASP_H, Model, Tracker

DEG = math.pi / 180
VIEWS = ("ARtag:0 ARtag:4", "ARtag:1 ARtag:4", "ARtag:2 ARtag:4", "ARtag:3 ARtag:4")
HELD = "ARtag:0 ARtag:4 | grasp"
RING = Ring(VIEWS, (0.0, 90 * DEG, 180 * DEG, 270 * DEG), 1.0 * DEG)
RHO = (0.0, 0.0, 0.05)
SIGMA = (1e-4, 0.0, 0.0, 0.0, 1e-4, 0.0, 0.0, 0.0, 1e-4)


def _label(phi: float) -> str:
    return VIEWS[int((phi % (2 * math.pi)) // (90 * DEG))]


def test_the_smoothed_bearing_of_a_wandering_run_is_where_it_stood() -> None:
    rng = make_rng(3, Stream.IDENTIFY, 7)
    phi = 10 * DEG
    steps, truth = [], []
    first = _label(phi)
    for t in range(200):
        truth.append(phi % (2 * math.pi))
        if t % 5 == 4:
            steps.append(("GRASP", 0.0, _label(phi)))
            continue
        theta = float(rng.uniform(-1.0, 1.0))
        phi += theta + float(rng.normal(0.0, slip(theta)))
        steps.append(("ORBIT", theta, _label(phi)))
    est = smooth_bearings(RING, (first, steps))
    pairs = zip(est, truth, strict=True)
    err = [abs((m - p + math.pi) % (2 * math.pi) - math.pi) for (m, _), p in pairs]
    assert np.median(err) < 4 * DEG and max(err[20:]) < 25 * DEG
    assert all(0.0 <= m < 2 * math.pi and s >= 0.0 for m, s in est)


def _samples() -> list[GraspSample]:
    """Grasps in the first view: held face-on (45 deg), failed a third off-centre."""
    held = [GraspSample(VIEWS[0], RHO, HELD, (45 + d) * DEG, 2 * DEG) for d in (-3, 0, 3)]
    fail = [GraspSample(VIEWS[0], RHO, VIEWS[0], b * DEG, 2 * DEG) for b in (10, 15, 75, 80)]
    return held + fail


def _library() -> Library:
    edges = (
        ModelEdge(VIEWS[0], "GRASP", HELD, 3, RHO, SIGMA),
        ModelEdge(VIEWS[0], "GRASP", VIEWS[0], 4, RHO, SIGMA),
        ModelEdge(HELD, "RELEASE", VIEWS[0], 3, (), ()),
    )
    return Library.build({"ARcube": ((*VIEWS, HELD), edges)})


def test_the_grasp_model_holds_where_grasps_held_and_falls_back_to_the_aspect_share() -> None:
    lib = _library()
    model = BearingGrasp(lib, RING, _samples(), 360)
    p = model.outcomes(RHO)[:, lib.index(HELD)]
    assert np.allclose(model.outcomes(RHO).sum(axis=1), 1.0)
    assert p[45] > 0.7 and p[12] < 0.2 and p[78] < 0.2
    # Another view, where nothing was tried: the floor only (no GRASP edge from it).
    assert p[135] < 0.05
    # Far from every rho tried: the view's share of holds, 3 of 7.
    far = model.outcomes((0.1, 0.05, -0.08))[:, lib.index(HELD)]
    assert abs(far[45] - 0.98 * 3 / 7 - 0.02 / len(lib.vocab)) < 0.02


def _planner() -> tuple[BearingPlanner, BearingRings]:
    lib = _library()
    grasp = BearingGrasp(lib, RING, _samples(), 360)
    rings = BearingRings(lib, (RING,), grasp=grasp)
    orbits = [("ORBIT", (float(t),)) for t in np.radians(np.arange(-180, 180, 5))]
    cands = with_release([*orbits, ("GRASP", RHO)])
    goal = parse_goal("held", get_object("ARcube"))
    assert not view_reachable(goal, lib.vocab)
    return BearingPlanner(lib, goal, cands, 4, rings, grasp), rings


def _at(deg: float, spread: float = 2.0) -> np.ndarray:
    d = (np.arange(360) + 0.5 - deg + 180) % 360 - 180
    f = np.exp(-0.5 * (d / spread) ** 2)
    return f / f.sum()


def test_the_plan_grasps_face_on_and_orbits_there_from_an_edge_of_the_view() -> None:
    planner, _ = _planner()
    centre = planner.decide_bearing(_at(45), 4)
    assert centre.action == "GRASP" and centre.success > 0.7
    edge = planner.decide_bearing(_at(12), 4)
    assert edge.action == "ORBIT" and 25 * DEG <= edge.rho[0] <= 40 * DEG
    # Where the GRASP failed it is not tried again: the plan moves.
    again = planner.decide_bearing(_at(45), 4, exclude={centre.index})
    assert again.action == "ORBIT" and abs(again.rho[0]) >= 5 * DEG


def test_a_failed_grasp_moves_the_bearing_belief_off_where_grasps_held() -> None:
    _, rings = _planner()
    lib = rings.lib
    cfg = BeliefConfig()
    m = rings.observation(0, "GRASP", RHO, cfg)
    f = _at(40, spread=15.0)
    post = f * m[:, lib.index(VIEWS[0])]
    post /= post.sum()
    assert post[35:55].sum() < 0.6 * f[35:55].sum()
    plain = RingLibrary(lib, (RING,)).observation(0, "GRASP", RHO, cfg)
    assert not np.allclose(plain, m)


def test_grasp_samples_round_trip_through_the_library(tmp_path) -> None:
    p = Provenance("r", "ARcube", "imsl", "meanvar", "plan", 0, 7, "x", "x")
    model = ObjectModel((p,), ((VIEWS[0], 1),), (), RING, "hand-made", tuple(_samples()))
    write_model(tmp_path, model)
    assert load_model(tmp_path / "ARcube").grasps == model.grasps


def test_one_surprising_grasp_fires_the_cusum_where_the_filter_reads_grasps_by_bearing() -> None:
    planner, rings = _planner()
    cfg = BeliefConfig()
    by_bearing = Tracker([Model("ARcube", planner, rings)], VIEWS[0], cfg, "cusum")
    assert by_bearing.fires(GRASP_H + 0.1, "GRASP") and by_bearing.stat == 0.0
    # An ORBIT's outcome as surprising adds to the CUSUM only (overshoots cost as much).
    assert not by_bearing.fires(GRASP_H + 0.1, "ORBIT") and by_bearing.stat > 0.0
    assert not by_bearing.fires(GRASP_H - 0.1, "GRASP")
    # A filter over aspects has no bearing to doubt: the CUSUM alone decides.
    plain = RingLibrary(rings.lib, (RING,))
    by_aspect = Tracker([Model("ARcube", planner, plain)], VIEWS[0], cfg, "cusum")
    assert not by_aspect.fires(GRASP_H + 0.1, "GRASP")
    off = Tracker([Model("ARcube", planner, rings)], VIEWS[0], cfg, "off")
    assert not off.fires(GRASP_H + 0.1, "GRASP")


def test_grasps_that_failed_from_a_place_count_against_it_in_the_whole_plan() -> None:
    """Failed GRASPs at 45 deg scale the hold odds there by c / (c + failures): the plan's
    success from there falls with each one, and with many it orbits away rather than grasping
    again (ORBIT back is worth no more: later steps see the same place)."""
    planner, _ = _planner()
    fresh = planner.decide_bearing(_at(45), 4)
    assert planner.decide_bearing(_at(45), 4, failed=np.zeros(360)).success == fresh.success
    place = planner.failed_place(_at(45))
    assert 0.8 < place.max() <= 1.0 and place.argmax() in (44, 45)  # one failure, there
    once = planner.decide_bearing(_at(45), 4, failed=place)
    many = planner.decide_bearing(_at(45), 4, failed=20 * place)
    assert fresh.action == "GRASP" and once.success < fresh.success
    assert many.success < once.success
    assert many.action == "ORBIT" or many.success < 0.5 * fresh.success
