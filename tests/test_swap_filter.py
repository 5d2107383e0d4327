"""The swap monitor's post-change filters (use.swap_filter) on hand-made rings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from atglab.seeding import Stream, make_rng
from learn.ring import Ring, slip
from use import ring_belief as rb
from use import swap_filter as sf
from use.belief import BeliefConfig, Library, cusum_update

CFG = BeliefConfig()
DEG = math.pi / 180
CANDS = [("ORBIT", (math.radians(d),)) for d in range(-180, 180, 5)]


def _tag_ring(widths_deg: list[float], first: int = 0) -> Ring:
    """A box's ring, faces a, b, c, d round the sides and t on top: arcs corner (a b t), face
    (b t), corner (b c t), ... with these widths, the ring starting at corner `first`."""
    faces = "abcd"
    labels = []
    for i in range(4):
        labels += [f"{faces[i]} {faces[(i + 1) % 4]} t", f"{faces[(i + 1) % 4]} t"]
    k = 2 * first
    labels, widths = labels[k:] + labels[:k], widths_deg[k:] + widths_deg[:k]
    w = np.radians(widths)
    starts = np.concatenate([[0.0], np.cumsum(w)[:-1]])
    return Ring(tuple(labels), tuple(float(s) for s in starts), 0.5 * DEG)


CUBE = _tag_ring([52, 38] * 4)
BOX = _tag_ring([46, 44] * 4, first=1)  # the same faces, other widths, another origin


def _library(rings: dict[str, Ring | None], labels: dict[str, tuple[str, ...]] | None = None):
    models = {
        o: (tuple(r.labels) if r is not None else (labels or {})[o], ()) for o, r in rings.items()
    }
    lib = Library.build(models)
    return rb.RingLibrary(lib, tuple(rings[o] for o in lib.objects))


def _label_at(ring: Ring, phi: float) -> str:
    i = int(np.searchsorted(np.asarray(ring.starts), phi % (2 * math.pi), side="right")) - 1
    return ring.labels[i]


def _at(cells: int, phi_deg: float, spread_deg: float = 1.0) -> np.ndarray:
    x = (np.arange(cells) + 0.5) * 360 / cells
    d = (x - phi_deg + 180) % 360 - 180
    f = np.exp(-0.5 * (d / spread_deg) ** 2) + 1e-12
    return f / f.sum()


def test_the_offset_between_two_rings_comes_from_their_shared_one_face_arcs() -> None:
    # One-face arcs are those whose view is a strict subset of both neighbours'.
    assert set(sf.one_face_centres(CUBE)) == {"a t", "b t", "c t", "d t"}
    assert sf.one_face_centres(CUBE)["b t"] == pytest.approx(71 * DEG)
    # The box starts at corner b-c: its face c is centred at 46 + 22 = 68 deg, the cube's at
    # 52 + 38 + 52 + 19 = 161 deg; every face says -93 (not the corners: they move with the
    # widths), and the map is phi_box = phi_cube - 93 deg.
    assert sf.ring_offset(CUBE, BOX) == pytest.approx(-93 * DEG)
    assert sf.ring_offset(BOX, CUBE) == pytest.approx(93 * DEG)
    assert sf.ring_offset(CUBE, CUBE) == pytest.approx(0.0, abs=1e-12)
    # Wrap-around: half a turn apart with the faces scattered either side of +-180 deg
    # (widths 50 / 40 against 52 / 38 move each face centre by a few degrees): the circular
    # mean, not the arithmetic one (which would say ~0).
    half = _tag_ring([50, 40, 54, 36, 50, 40, 54, 36], first=2)
    off = sf.ring_offset(CUBE, half)
    assert off is not None
    assert abs(abs(off) - math.pi) < 5 * DEG
    diffs = [
        (sf.one_face_centres(half)[k] - c + math.pi) % (2 * math.pi) - math.pi
        for k, c in sf.one_face_centres(CUBE).items()
    ]
    assert min(diffs) < 0 < max(diffs)  # the faces really do straddle +-180
    # A tag look-alike (two faces' ids exchanged): two faces say 0, two say 180, no majority.
    mirror = Ring(
        tuple(lbl.replace("a", "X").replace("c", "a").replace("X", "c") for lbl in CUBE.labels),
        CUBE.starts,
        CUBE.softness,
    )
    assert sf.ring_offset(CUBE, mirror) is None
    # No ring, or no shared one-face arc: no map.
    assert sf.ring_offset(CUBE, None) is None and sf.ring_offset(None, CUBE) is None
    other = Ring(("p q", "q", "q r", "r"), tuple(np.radians([0, 90, 180, 270])), 0.01)
    assert sf.ring_offset(CUBE, other) is None


def test_map_bearing_moves_a_belief_round_the_circle() -> None:
    f = _at(360, 10.5, 3.0)
    g = sf.map_bearing(f, -93 * DEG)
    assert np.argmax(g) == int((10.5 - 93) % 360)
    np.testing.assert_allclose(g, np.roll(f, -93), atol=1e-12)  # a whole-cell move is a roll
    h = sf.map_bearing(f, 0.25 * DEG)  # a quarter cell: split between the neighbours
    assert g.sum() == pytest.approx(1.0) and h.sum() == pytest.approx(1.0)
    mean = float(np.angle((h * np.exp(1j * np.radians(np.arange(360) + 0.5))).sum()))
    assert math.degrees(mean) == pytest.approx(10.75, abs=0.01)


def _swap_episode(
    post_change: bool, seed: int, own_box: np.ndarray | None
) -> tuple[list[float], rb.RingBelief]:
    """The cube decided, known within a degree; the box in its place since the decision;
    three test-monitor ORBITs, with the post-change filters or the box's own alone. `own_box`:
    the box's own filter at the decision (as the pre-swap history of another object left it)."""
    rl = _library({"cube": CUBE, "box": BOX})
    cube, box = rl.lib.objects.index("cube"), rl.lib.objects.index("box")
    off = sf.ring_offset(CUBE, BOX)
    assert off is not None
    rng = make_rng(seed, Stream.IDENTIFY, 31)
    phi = float(rng.uniform(0, 2 * math.pi))  # the physical bearing, in the cube's frame
    filters = [np.empty(0), np.empty(0)]
    filters[cube] = _at(rl.cells, math.degrees(phi) + float(rng.normal(0, 1.0)))
    filters[box] = own_box if own_box is not None else sf.map_bearing(filters[cube], off)
    b = rb.RingBelief(tuple(filters), np.array([0.02, 0.98]) if cube else np.array([0.98, 0.02]))
    pc = sf.start(rl, b, cube, CFG) if post_change else None
    stat, trace = np.zeros(2), []
    for _ in range(3):
        alt = None if pc is None else pc.filters
        best, _ = rb.choose_test(rl, b, CANDS, CFG, decided=cube, alternatives=alt)
        theta = CANDS[best][1][0]
        phi += theta + float(rng.normal(0.0, slip(theta)))
        z = _label_at(BOX, phi + off)
        b, log_ev = rb.step(rl, b, "ORBIT", (theta,), z, CFG)
        if pc is not None:
            pc = sf.advance(rl, pc, "ORBIT", (theta,), z, CFG, log_ev)
        stat = cusum_update(stat, log_ev, cube)
        if pc is not None:
            stat = sf.statistic(pc, stat)
            pc = sf.renew(pc, b, CFG)
        trace.append(float(stat[box]))
    return trace, b


def test_a_swap_is_flagged_sooner_from_the_decided_bearing_than_from_a_lost_own_filter() -> None:
    # The box's own filter knows nothing of the bearing (uniform: a history it explained
    # badly); the post-change filter starts from the cube's, mapped. Three test actions push
    # the box's CUSUM past h = 4 from the mapped bearing in 7 of 8 episodes, from its own in
    # at most 1. (The eighth, seed 0, starts a degree from a boundary that the face-centre map
    # places 3 deg off: the widths differ, so only the face normals line up.)
    uniform = np.full(360, 1 / 360)
    flagged = {"own": 0, "post": 0}
    for seed in range(8):
        own, _ = _swap_episode(False, seed, uniform)
        post, _ = _swap_episode(True, seed, uniform)
        flagged["own"] += max(own) > 4.0
        flagged["post"] += max(post) > 4.0
        assert max(post) >= max(own) - 1e-9, (seed, post, own)
    assert flagged["own"] <= 1 and flagged["post"] >= 7, flagged


def test_the_statistic_is_the_largest_sum_over_change_times() -> None:
    rl = _library({"cube": CUBE, "box": BOX})
    cube, box = rl.lib.objects.index("cube"), rl.lib.objects.index("box")
    f = _at(rl.cells, 30.0)
    b = rb.RingBelief((f, f), np.array([0.5, 0.5]))
    zi = rl.lib.index("b t")
    pc = sf.start(rl, b, cube, CFG)
    hyps = pc.hypotheses[box]
    assert pc.hypotheses[cube] is None and hyps is not None and len(hyps) == 1
    assert np.argmax(hyps[0][0]) == np.argmax(sf.map_bearing(f, -93 * DEG))
    # A step whose evidence favours the box raises S_box by exactly its LLR.
    log_ev = np.zeros(2)
    log_ev[cube] = -2.0
    pc2 = sf.advance(rl, pc, "ORBIT", (0.5,), "b t", CFG, log_ev)
    _, lev_box = rb.filter_update(rl, hyps[0][0], box, "ORBIT", (0.5,), zi, CFG)
    s = sf.statistic(pc2, np.zeros(2))
    assert s[box] == pytest.approx(max(0.0, lev_box + 2.0)) and s[box] > 0
    assert s[cube] == 0.0
    # Renewing adds the change-after-now hypothesis to the kept one.
    renewed = sf.renew(pc2, b, CFG).hypotheses[box]
    assert renewed is not None and len(renewed) == 2 and renewed[-1][1] == 0.0
    # Without evidence (a repeated GRASP) nothing is added.
    quiet = sf.advance(rl, pc, "ORBIT", (0.5,), "b t", CFG, log_ev, evidence=False)
    assert sf.statistic(quiet, np.zeros(2))[box] == 0.0
    # A hypothesis whose sum fell below 0 is kept (it may yet be the best change time), and
    # past MAX_HYPOTHESES the lowest sums are dropped.
    g = pc.filters[box]
    hyps_neg = tuple(None if o == cube else ((g, -1.0),) for o in range(2))
    out = sf.renew(sf.PostChange(cube, pc.offsets, hyps_neg), b, CFG).hypotheses[box]
    assert out is not None and [h[1] for h in out] == [-1.0, 0.0]
    many = tuple(
        None if o == cube else tuple((g, float(k)) for k in range(sf.MAX_HYPOTHESES))
        for o in range(2)
    )
    out = sf.renew(sf.PostChange(cube, pc.offsets, many), b, CFG).hypotheses[box]
    assert out is not None and len(out) == sf.MAX_HYPOTHESES
    # the lowest sum (the old 0) dropped, the fresh change time (0) added
    assert sorted(h[1] for h in out)[:2] == [0.0, 1.0] and out[-1][1] == 0.0


def test_objects_without_a_ring_or_a_map_keep_their_own_filter() -> None:
    # The sparse cube (no ring) and a ring sharing no one-face arc with the decided one.
    other = Ring(("p q", "q", "q r", "r"), tuple(np.radians([0, 90, 180, 270])), 0.01)
    rl = _library({"cube": CUBE, "sparse": None, "other": other}, labels={"sparse": ("a t", "t")})
    cube = rl.lib.objects.index("cube")
    b, _ = rb.initial(rl, "a t", CFG)
    pc = sf.start(rl, b, cube, CFG)
    assert all(h is None for h in pc.hypotheses)
    b2, log_ev = rb.step(rl, b, "ORBIT", (0.5,), "a b t", CFG)
    pc = sf.advance(rl, pc, "ORBIT", (0.5,), "a b t", CFG, log_ev)
    stat = cusum_update(np.zeros(3), log_ev, cube)
    np.testing.assert_array_equal(sf.statistic(pc, stat), stat)  # today's CUSUM unchanged
    # Nor does the test monitor's score change without a map.
    a = rb.expected_llr(rl, b2, "ORBIT", (0.7,), CFG, cube)
    assert rb.expected_llr(rl, b2, "ORBIT", (0.7,), CFG, cube, alternatives=pc.filters) == a


def test_the_post_change_filters_are_deterministic() -> None:
    uniform = np.full(360, 1 / 360)
    one, b1 = _swap_episode(True, 2, uniform)
    two, b2 = _swap_episode(True, 2, uniform)
    assert one == two
    for f, g in zip(b1.filters, b2.filters, strict=True):
        assert f.tobytes() == g.tobytes()
