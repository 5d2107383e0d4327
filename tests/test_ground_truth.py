"""Ground truth: the pure edge computation, and a reduced real build that is deterministic."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analyze.__main__ import main
from analyze.truth.aspect_map import AspectMap, orbit_truth, regions
from analyze.truth.grasp_grid import _grasp_edges
from analyze.truth.ground_truth import TruthError, read_truth
from analyze.truth.refinement import changed_midpoints, rho_refinements
from lab.aspect_survey import DOCUMENTED_ASPECTS


def test_orbit_truth_on_a_two_region_map() -> None:
    # Half the circle is A, half is B: from A, staying in A has mean 0 (symmetric), going to B
    # has mean pi (the far half), and every start/theta pair is counted once.
    n = 36
    amap = AspectMap(
        np.array([k * 2 * math.pi / n for k in range(n)]), ["A"] * (n // 2) + ["B"] * (n // 2)
    )
    truth = orbit_truth(amap)
    assert set(truth) == {("A", "A"), ("A", "B"), ("B", "A"), ("B", "B")}
    assert sum(count for _, count, _ in truth.values()) == n * n
    assert abs(truth[("A", "A")][0]) < 1e-9
    assert abs(abs(truth[("A", "B")][0]) - math.pi) < 0.1 + 1e-9
    widths = regions(amap)
    assert widths["A"][0] == pytest.approx(180.0)


@pytest.mark.slow
def test_reduced_build_is_deterministic_and_finds_the_documented_aspects(tmp_path) -> None:
    outs = [tmp_path / "a", tmp_path / "b"]
    for out in outs:
        assert (
            main(
                [
                    "ground-truth",
                    "--out",
                    str(out),
                    "--actions",
                    "orbit",
                    "--step-deg",
                    "10",
                    "--validate",
                    "4",
                    "--quiet",
                ]
            )
            == 0
        )
    files = sorted(
        p.relative_to(outs[0]) for p in outs[0].rglob("*") if p.is_file() and p.suffix != ".png"
    )
    assert files
    for rel in files:
        assert (outs[0] / rel).read_bytes() == (outs[1] / rel).read_bytes(), rel
    truth = read_truth(outs[0])
    assert set(truth.aspects) == DOCUMENTED_ASPECTS
    assert len(truth.orbit) == 64
    assert truth.actions == ("ORBIT",)
    assert (outs[0] / "aspect_regions.png").stat().st_size > 0


def test_refinement_bisects_towards_where_the_outcome_changes() -> None:
    """Start angles and rho are refined only between neighbours whose outcomes differ, one
    bisection step at a time, and never below the resolution; iterating locates the boundary."""
    assert changed_midpoints([0.0, 10.0, 20.0], [1, 1, 0], 2.0) == [15.0]
    assert changed_midpoints([20.0, 0.0, 10.0], [0, 1, 1], 2.0) == [15.0]  # any order
    assert changed_midpoints([0.0, 1.5], [1, 0], 2.0) == []  # already fine enough

    def holds(rho: tuple) -> bool:  # a grasp holds below z = 0.11, whatever x and y
        return rho[2] < 0.11

    points = {(x, 0.0, z): holds((x, 0.0, z)) for x in (-0.1, 0.1) for z in (-0.08, 0.06, 0.2)}
    rounds = 0
    while new := rho_refinements(points, (0.05, 0.05, 0.01)):
        assert all(p[0] in (-0.1, 0.1) and p[1] == 0.0 for p in new)  # only z changes outcome
        points.update({p: holds(p) for p in new})
        rounds += 1
    zs = sorted({p[2] for p in points})
    held = max(z for z in zs if z < 0.11)
    failed = min(z for z in zs if z >= 0.11)
    assert failed - held <= 0.01 and rounds == 4  # 0.14 m bisected to 8.75 mm


def test_refined_grasps_add_transitions_but_not_samples_of_the_grid_edges() -> None:
    """The edges' mu and Sigma are the regular grid's (a uniform design); a transition only a
    refinement showed is still an edge, fitted to its own samples."""

    def row(rho, to, released="", refined=False):
        r = {"phi_deg": 0.0, "aspect_from": "A", "rho": rho, "aspect_to": to}
        r["aspect_released"] = released
        return r | ({"refined": True} if refined else {})

    outcomes = [
        row([0.0, 0.0, 0.0], "A | grasp", "A"),
        row([0.1, 0.0, 0.0], "A | grasp", "A"),
        row([0.05, 0.0, 0.1], "A | grasp", "A", refined=True),
        row([0.0, 0.0, 0.2], "A"),
        row([0.0, 0.0, 0.15], "B", refined=True),
    ]
    rows, grasp_aspects = _grasp_edges(outcomes)
    edges = {(r["aspect_from"], r["action"], r["aspect_to"]): r for r in rows}
    assert grasp_aspects == {"A | grasp"}
    assert edges[("A", "GRASP", "A | grasp")]["n"] == 2
    assert edges[("A", "GRASP", "A | grasp")]["mu"] == pytest.approx([0.05, 0.0, 0.0])
    assert edges[("A", "GRASP", "B")]["mu"] == pytest.approx([0.0, 0.0, 0.15])
    assert edges[("A | grasp", "RELEASE", "A")]["n"] == 2
    assert len(edges) == 4


def test_missing_truth_is_a_clear_error(tmp_path) -> None:
    with pytest.raises(TruthError, match="ground-truth"):
        read_truth(tmp_path / "nothing")
