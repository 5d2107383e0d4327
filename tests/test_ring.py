"""Aspect rings (learn.ring) and the belief over (object, bearing) on hand-made rings."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from atglab.seeding import Stream, make_rng
from learn.forward import ModelEdge
from learn.library import load_model
from learn.ring import (
    Ring,
    RingError,
    fit_ring,
    fit_ring_sequence,
    grid,
    membership,
    orbit_kernel,
    ring_loglik,
    sequence_loglik,
    shift,
    slip,
)
from use import ring_belief as rb
from use.belief import BeliefConfig, Library

CFG = BeliefConfig()
DEG = math.pi / 180


def _ring(widths_deg: list[float], labels: list[str] | None = None, soft: float = 0.5) -> Ring:
    w = np.radians(widths_deg)
    assert abs(w.sum() - 2 * math.pi) < 1e-9
    labels = labels or [f"v{i}" for i in range(len(w))]
    starts = np.concatenate([[0.0], np.cumsum(w)[:-1]])
    return Ring(tuple(labels), tuple(float(s) for s in starts), soft * DEG)


def _label_at(ring: Ring, phi: float) -> str:
    phi = phi % (2 * math.pi)
    i = int(np.searchsorted(np.asarray(ring.starts), phi, side="right")) - 1
    return ring.labels[i]


def _experiences(ring: Ring, n: int, seed: int) -> list[tuple[str, float, str]]:
    """A robot wandering around the ring with random ORBITs, seeing the arc it is in."""
    rng = make_rng(seed, Stream.IDENTIFY, 99)
    phi, out = float(rng.uniform(0, 2 * math.pi)), []
    for _ in range(n):
        theta = float(rng.uniform(-math.pi, math.pi))
        before = _label_at(ring, phi)
        phi += theta + float(rng.normal(0.0, slip(theta)))
        out.append((before, theta, _label_at(ring, phi)))
    return out


# The cube's and the box's rings: the same 8 views in the same order, other widths.
CUBE = _ring([52, 38, 52, 38, 52, 38, 52, 38])
BOX = _ring([46, 44, 46, 44, 46, 44, 46, 44])


def test_membership_is_a_partition_and_wraps_round_the_circle() -> None:
    ring = _ring([100, 120, 140])
    r = membership(ring, 360)
    np.testing.assert_allclose(r.sum(axis=1), 1.0)
    phi = grid(360)
    # Cells deep inside an arc belong to it; the last arc runs up to 2 pi, next to the first.
    assert r[np.argmin(abs(phi - 50 * DEG)), 0] > 0.999
    assert r[np.argmin(abs(phi - 357.5 * DEG)), 2] > 0.999
    # Half a degree either side of the boundary at 0 = 2 pi (one softness): 84 % each way.
    assert r[np.argmin(abs(phi - 359.5 * DEG)), 2] == pytest.approx(0.841, abs=0.01)
    assert r[np.argmin(abs(phi - 0.5 * DEG)), 0] == pytest.approx(0.841, abs=0.01)
    # A ring that starts elsewhere is refused (starts[0] is the origin), as are repeats.
    with pytest.raises(RingError):
        Ring(("a", "b"), (0.1, 1.0), 0.01)
    with pytest.raises(RingError):
        Ring(("a", "a"), (0.0, 1.0), 0.01)


def test_orbit_kernel_moves_mass_and_wraps_at_pi() -> None:
    f = np.zeros(360)
    f[350] = 1.0  # at 350.5 deg
    moved = shift(f, orbit_kernel(math.radians(20), 360))
    assert moved.sum() == pytest.approx(1.0)
    assert int(np.argmax(moved)) == 10  # 370.5 deg wraps to 10.5
    back = shift(moved, orbit_kernel(-math.radians(20), 360))
    assert int(np.argmax(back)) == 350
    # A half turn either way lands in the same place (-pi and pi are one bearing).
    a = shift(f, orbit_kernel(math.pi, 360))
    b = shift(f, orbit_kernel(-math.pi, 360))
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_fit_recovers_order_and_widths_from_experiences_alone() -> None:
    for truth in (CUBE, BOX):
        ex = _experiences(truth, 1000, seed=1)
        ring = fit_ring(ex)
        # Same cyclic order (the fit's origin is its own: compare by rotation).
        k = ring.labels.index(truth.labels[0])
        assert ring.labels[k:] + ring.labels[:k] == truth.labels
        widths = np.roll(ring.widths, -k)
        np.testing.assert_allclose(np.degrees(widths), np.degrees(truth.widths), atol=2.5)
        assert ring.loglik == pytest.approx(ring_loglik(ring, ex), abs=1e-9)
        # The box's experiences are likelier under the box's ring than under the cube's.
    # (by little per ORBIT when each starts anywhere in its arc: the rings differ at the edges)
    ex_box = _experiences(BOX, 1000, seed=2)
    assert ring_loglik(BOX, ex_box) > ring_loglik(CUBE, ex_box) + 0.01


def _learning_run(ring: Ring, n: int, seed: int) -> tuple[str, list[tuple[str, float, str]]]:
    """A run whose ORBIT starts are placed, not uniform in their arcs, differently per arc (as a
    learner's are): arriving in an even-numbered arc by a small ORBIT (|theta| < 0.6), it
    retraces it (so it starts next to the boundary it just crossed); else a random theta. A
    fifth of the actions are a GRASP (a grasp aspect, no arc) and its RELEASE."""
    rng = make_rng(seed, Stream.IDENTIFY, 100)
    phi = float(rng.uniform(0, 2 * math.pi))
    first, steps, last = _label_at(ring, phi), [], 0.0
    while len(steps) < n:
        if rng.random() < 0.1:
            phi += float(rng.normal(0.0, 0.02))
            steps.append(("GRASP", 0.0, "v | grasp"))
            phi += float(rng.normal(0.0, 0.05))
            steps.append(("RELEASE", 0.0, _label_at(ring, phi)))
            last = 0.0
            continue
        here = ring.labels.index(_label_at(ring, phi))
        if here % 2 == 0 and 0 < abs(last) < 0.6:
            theta = -last
        else:
            theta = float(rng.uniform(-math.pi, math.pi))
            if rng.random() < 0.5:
                theta *= 0.2
        phi += theta + float(rng.normal(0.0, slip(theta)))
        steps.append(("ORBIT", theta, _label_at(ring, phi)))
        last = theta
    return first, steps


@pytest.mark.slow  # two ML fits over 1000 ORBITs, the sequence one a filter per evaluation: ~20 s
def test_sequence_fit_recovers_widths_from_placed_starts_where_the_experience_fit_is_biased() -> (
    None
):
    runs = [_learning_run(BOX, 600, seed) for seed in (0, 1)]
    exps = []
    for first, steps in runs:
        before = first
        for action, theta, after in steps:
            if action == "ORBIT":
                exps.append((before, theta, after))
            before = after
    exp_fit = fit_ring([e for e in exps if "grasp" not in e[0]])
    seq_fit = fit_ring_sequence(runs, exp_fit)
    assert seq_fit.labels == exp_fit.labels  # the experience fit's order, kept
    # The fit's origin is its own: compare by rotation.
    k = exp_fit.labels.index(BOX.labels[0])
    assert exp_fit.labels[k:] + exp_fit.labels[:k] == BOX.labels
    exp_err = np.degrees(np.roll(exp_fit.widths, -k) - BOX.widths)
    seq_err = np.degrees(np.roll(seq_fit.widths, -k) - BOX.widths)
    rms = lambda e: float(np.sqrt(np.mean(e**2)))  # noqa: E731
    bias = lambda e: float(e[::2].mean() - e[1::2].mean())  # noqa: E731  even arcs vs odd
    # The experience fit turns the retraced crossings into a width difference between the even
    # and the odd arcs (seen: +7.5 deg, rms 4.3 deg); the sequence fit, tracking the bearing,
    # does not (seen: +2.6, rms 1.9).
    assert bias(exp_err) > 4.0
    assert abs(bias(seq_err)) < 0.5 * bias(exp_err)
    assert rms(seq_err) < 0.6 * rms(exp_err)
    assert np.abs(seq_err).max() < 4.0
    # A maximum of the sequence likelihood: at least as likely as the truth itself.
    assert sequence_loglik(seq_fit, runs) >= sequence_loglik(BOX, runs) - 0.5


def test_fit_refuses_too_little() -> None:
    with pytest.raises(RingError):
        fit_ring([("a", 0.1, "a")] * 10)
    with pytest.raises(RingError):
        fit_ring([("a", 1.0, "b"), ("b", 1.0, "a")])


def test_ring_round_trips_through_json_and_old_libraries_load_without(tmp_path) -> None:
    assert Ring.from_dict(json.loads(json.dumps(BOX.to_dict()))) == BOX
    # A ring.json with the orbit warp's kappa: read when it is 0, refused otherwise.
    assert Ring.from_dict({**BOX.to_dict(), "kappa": 0.0}) == BOX
    with pytest.raises(RingError, match="orbit warp"):
        Ring.from_dict({**BOX.to_dict(), "kappa": 0.02})
    folder = tmp_path / "ARcube"
    folder.mkdir()
    model = {
        "runs": [
            {
                "run_id": "r",
                "object": "ARcube",
                "policy": "imsl",
                "reward": "meanvar",
                "rule": "plan",
                "seed": 0,
                "budget": 1,
                "run_code_version": "x",
                "code_version": "x",
            }
        ],
        "aspects": [{"aspect": "v0", "visits": 1}],
        "edges": [],
    }
    (folder / "model.json").write_text(json.dumps(model))
    assert load_model(folder).ring is None  # a library built before rings
    (folder / "ring.json").write_text(json.dumps({"ring": BOX.to_dict(), "note": "fitted"}))
    assert load_model(folder).ring == BOX
    assert load_model(folder).grasps == ()  # a library built before grasps had bearings


def _library(rings: dict[str, Ring], grasp: dict[str, list[ModelEdge]] | None = None):
    models = {o: (tuple(r.labels), tuple((grasp or {}).get(o, []))) for o, r in rings.items()}
    lib = Library.build(models)
    return rb.RingLibrary(lib, tuple(rings[o] for o in lib.objects))


def _at(rl: rb.RingLibrary, phi_deg: float) -> np.ndarray:
    f = np.full(rl.cells, 1e-12)
    f[int(phi_deg) % rl.cells] = 1.0
    return f / f.sum()


def test_a_certain_transition_moves_all_mass_and_an_impossible_one_removes_it() -> None:
    rl = _library({"cube": CUBE, "box": BOX})
    o = rl.lib.objects.index("cube")
    # Certainly at 10 deg (inside v0, 0-52): ORBIT 60 deg lands at 70, inside v1 (52-90).
    _, zdist = rb.predict(rl, _at(rl, 10), o, "ORBIT", (math.radians(60),), CFG)
    assert zdist.sum() == pytest.approx(1.0)
    assert zdist[rl.lib.index("v1")] > 1 - CFG.obs_error
    # Both objects known at 30 deg: ORBIT +20 lands at 50.5: v0 for the cube, v1 for the box.
    b = rb.RingBelief((_at(rl, 30), _at(rl, 30)), np.array([0.5, 0.5]))
    after, log_ev = rb.step(rl, b, "ORBIT", (math.radians(20),), "v1", CFG)
    assert after.weights.sum() == pytest.approx(1.0)
    assert after.weights[rl.lib.objects.index("box")] > 0.95
    assert log_ev[o] < log_ev[rl.lib.objects.index("box")] - 2.0
    for f in after.filters:
        assert f.sum() == pytest.approx(1.0) and np.all(f > 0)


def test_floors_keep_the_belief_finite_under_contradiction() -> None:
    rl = _library({"cube": CUBE, "box": BOX})
    b, _ = rb.initial(rl, "v0", CFG)
    for k in range(200):  # an observation no ring predicts after any move, over and over
        b, log_ev = rb.step(rl, b, "ORBIT", (0.3,), rl.lib.vocab[-1] if k % 2 else "v3", CFG)
        assert np.all(np.isfinite(log_ev))
    assert np.all(np.isfinite(b.weights)) and np.all(b.weights > 0)
    assert b.weights.sum() == pytest.approx(1.0)
    for f in b.filters:
        assert np.all(np.isfinite(f)) and f.sum() == pytest.approx(1.0)


def test_grasp_edges_are_read_at_the_bearing_belief_and_leave_phi_in_place() -> None:
    held = {
        "cube": [ModelEdge("v0", "GRASP", "v0 | grasp", 10, (0.0, 0.0, 0.0), (1e-4,) * 9)],
        "box": [ModelEdge("v0", "GRASP", "v0", 10, (0.0, 0.0, 0.0), (1e-4,) * 9)],
    }
    rl = _library({"cube": CUBE, "box": BOX}, held)
    b = rb.RingBelief((_at(rl, 20), _at(rl, 20)), np.array([0.5, 0.5]))
    after, _ = rb.step(rl, b, "GRASP", (0.0, 0.0, 0.0), "v0 | grasp", CFG)
    assert after.weights[rl.lib.objects.index("cube")] > 0.9
    # The bearing did not move (only the grasp's small spread).
    assert abs(int(np.argmax(after.filters[0])) - 20) <= 1


def test_info_gain_picks_the_telling_theta_and_orbits_alone_tell_the_widths_apart() -> None:
    rl = _library({"cube": CUBE, "box": BOX})
    cands = [("ORBIT", (math.radians(d),)) for d in range(-180, 180, 5)]
    # Both known at 3.5 deg (inside v0): the cube's v0 ends at 52, the box's at 46 (and
    # its v7 starts at 316, the cube's at 322), so a theta landing where the two rings show
    # different views is the one that tells; most thetas land in the same view on both.
    b = rb.RingBelief((_at(rl, 3), _at(rl, 3)), np.array([0.5, 0.5]))
    best, gains = rb.choose(rl, b, cands, CFG)
    landing = math.radians(3.5) + cands[best][1][0]
    assert _label_at(CUBE, landing) != _label_at(BOX, landing)
    assert gains[best] > 0.5
    assert sorted(gains)[len(gains) // 2] < 0.05
    # Episodes on the toy pair: the true ring, a random start, ORBITs chosen by info gain,
    # which also values finding the bearing (localise): about the object alone, the greedy
    # robot sweeps a boundary both rings share in 5 deg steps and decides nothing in 12.
    for truth_name, truth in (("cube", CUBE), ("box", BOX)):
        for seed in range(3):
            rng = make_rng(seed, Stream.IDENTIFY, 7)
            phi = float(rng.uniform(0, 2 * math.pi))
            b, _ = rb.initial(rl, _label_at(truth, phi), CFG)
            for _ in range(12):
                if b.weights.max() >= 0.95:
                    break
                best, _ = rb.choose(rl, b, cands, CFG, localise=0.3)
                theta = cands[best][1][0]
                phi += theta + float(rng.normal(0.0, slip(theta)))
                b, _ = rb.step(rl, b, "ORBIT", (theta,), _label_at(truth, phi), CFG)
            assert rl.lib.objects[int(np.argmax(b.weights))] == truth_name
            assert b.weights.max() >= 0.95


def test_the_test_monitor_aims_where_the_decided_ring_and_the_others_disagree() -> None:
    from use.belief import cusum_update

    rl = _library({"cube": CUBE, "box": BOX})
    cube, box = rl.lib.objects.index("cube"), rl.lib.objects.index("box")
    cands = [("ORBIT", (math.radians(d),)) for d in range(-180, 180, 5)]
    b = rb.RingBelief((_at(rl, 3), _at(rl, 3)), np.array([0.02, 0.98]))
    best, scores = rb.choose_test(rl, b, cands, CFG, decided=cube)
    landing = math.radians(3.5) + cands[best][1][0]
    assert _label_at(CUBE, landing) != _label_at(BOX, landing)
    # The score is KL(p_box || p_cube) of the predicted views, and ~0 where both rings agree.
    _, p_cube = rb.predict(rl, b.filters[cube], cube, *cands[best], CFG)
    _, p_box = rb.predict(rl, b.filters[box], box, *cands[best], CFG)
    assert scores[best] == pytest.approx(float(p_box @ np.log(p_box / p_cube)), rel=1e-6)
    assert scores[best] > 1.0
    assert sorted(scores)[len(scores) // 2] < 0.05
    # Decided "cube" but the box is in front, the bearing known: three test actions push the
    # box's CUSUM to >= 3 nats each time (h = 4 needs a fourth now and then: the perception
    # error caps one step's ratio), random thetas from the same bearings to far less.
    for seed in range(3):
        sums = {}
        for policy in ("test", "random"):
            rng = make_rng(seed, Stream.IDENTIFY, 8)
            phi = math.radians(float(rng.uniform(0, 360)))
            cell = math.degrees(phi)
            bb = rb.RingBelief((_at(rl, cell), _at(rl, cell)), np.array([0.02, 0.98]))
            stat = np.zeros(2)
            for _ in range(3):
                if policy == "test":
                    best, _ = rb.choose_test(rl, bb, cands, CFG, decided=cube)
                else:
                    best = int(rng.integers(len(cands)))
                theta = cands[best][1][0]
                phi += theta + float(rng.normal(0.0, slip(theta)))
                bb, log_ev = rb.step(rl, bb, "ORBIT", (theta,), _label_at(BOX, phi), CFG)
                stat = cusum_update(stat, log_ev, cube)
            sums[policy] = float(stat[box])
        assert sums["test"] > 3.0
        assert sums["test"] > sums["random"] + 1.5


def test_the_test_monitor_weighs_the_others_half_by_their_weights_half_alike() -> None:
    far = _ring([90, 90, 90, 90])  # its views v0-v3 at other bearings than the cube's
    rl = _library({"cube": CUBE, "box": BOX, "far": far})
    cube, box, f = (rl.lib.objects.index(o) for o in ("cube", "box", "far"))
    filters = [_at(rl, 3)] * 3
    w = np.zeros(3)
    w[[box, cube, f]] = (0.09, 0.9, 0.01)
    b = rb.RingBelief(tuple(filters), w)
    act = ("ORBIT", (math.radians(45),))
    kl = {}
    for o in (box, f):
        _, p_o = rb.predict(rl, filters[o], o, *act, CFG)
        _, p_d = rb.predict(rl, filters[cube], cube, *act, CFG)
        kl[o] = float(p_o @ np.log(p_o / p_d))
    both = rb.expected_llr(rl, b, *act, CFG, decided=cube)
    assert both == pytest.approx(0.5 * (0.9 * kl[box] + 0.1 * kl[f]) + 0.25 * (kl[box] + kl[f]))
    assert rb.expected_llr(rl, b, *act, CFG, decided=cube, uniform=1.0) == pytest.approx(
        (kl[box] + kl[f]) / 2
    )
    # Evidence since the decision scales each one's uniform share by its likelihood ratio.
    since = np.zeros(3)
    since[f] = math.log(4.0)
    assert rb.expected_llr(rl, b, *act, CFG, decided=cube, since=since) == pytest.approx(
        0.5 * (0.9 * kl[box] + 0.1 * kl[f]) + 0.25 * (kl[box] + 4.0 * kl[f])
    )


# A near twin of the cube: one boundary 2 deg off (50 instead of 52). A look-alike with the
# cube's views at its first four arcs and the last four in another order: told apart from the
# cube by ~6 nats wherever the robot lands on its second half, by nothing on its first.
TWIN = _ring([50, 40, 52, 38, 52, 38, 52, 38])
HALF = _ring([52, 38, 52, 38, 52, 38, 52, 38], ["v0", "v1", "v2", "v3", "v6", "v7", "v4", "v5"])


def _blob(centre_deg: float, sd_deg: float, cells: int = 360) -> np.ndarray:
    d = (np.arange(cells) + 0.5 - centre_deg + 180) % 360 - 180
    p = np.exp(-0.5 * (d / sd_deg) ** 2)
    return p / p.sum()


def _twin_and_half(ruled_out: float):
    """Decided cube, the bearing known to 2 deg at 20 deg; the twin and HALF left, HALF's
    weight and evidence since the decision down by `ruled_out` nats."""
    rl = _library({"cube": CUBE, "twin": TWIN, "half": HALF})
    cube, twin, half = (rl.lib.objects.index(o) for o in ("cube", "twin", "half"))
    w = np.zeros(3)
    w[[cube, twin, half]] = (0.96, 0.02, 0.02 * math.exp(-ruled_out))
    b = rb.RingBelief(tuple(_blob(20, 2) for _ in range(3)), w / w.sum())
    since = np.zeros(3)
    since[half] = -ruled_out
    return rl, b, since, cube, twin, half


def test_posterior_weights_test_the_near_twin_once_the_look_alike_is_ruled_out() -> None:
    # The monitor's first action ruled HALF out (6 nats against it). Without that evidence the
    # score keeps a quarter of its weight on HALF (the uniform share) and aims where HALF's
    # views differ, which tells the twin nothing; with the weights of the evidence since the
    # decision it aims at the one boundary where the cube and the twin differ.
    rl, b, since, cube, twin, half = _twin_and_half(6.0)
    cands = [("ORBIT", (math.radians(d),)) for d in range(-180, 180, 5)]

    def twin_kl(i: int) -> float:
        zd = rb._predicted_views(rl, b, *cands[i], CFG, None, cube)
        return float(zd[twin] @ np.log(zd[twin] / zd[cube]))

    best_kl = max(twin_kl(i) for i in range(len(cands)))
    lin, _ = rb.choose_test(rl, b, cands, CFG, cube)
    post, _ = rb.choose_test(rl, b, cands, CFG, cube, since=since)
    assert twin_kl(lin) < 0.01 < 0.2 < twin_kl(post) == pytest.approx(best_kl)
    assert 46 <= 20 + math.degrees(cands[post][1][0]) <= 54  # at the twin's 50-deg boundary
