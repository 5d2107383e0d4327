"""The lift ground truth: the resting faces, the psi grid's masses, the masses of the chains'
transitions, the lift part of a score, and (slow) a reduced real build on two faces."""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from analyze.scores.lift_score import first_found, lift_score
from analyze.truth.grasp_model import GraspRule
from analyze.truth.ground_truth import read_truth
from analyze.truth.lift_edges import chain_samples, merge_edges, reweighted
from analyze.truth.lift_truth import LiftDesign, Masses, build_lift, read_masses
from analyze.truth.resting import RESTING_FACES, PsiPoint, face_up_quat, psi_grid
from atglab.objects import FACES
from collect.config import LiftConfig


@pytest.mark.parametrize("face", RESTING_FACES)
def test_face_up_quat_turns_that_face_up_and_keeps_the_yaw(face: str) -> None:
    matrix = np.empty(9)
    mujoco.mju_quat2Mat(matrix, face_up_quat(face, 0.7))
    up = matrix.reshape(3, 3) @ np.array(FACES[face])
    assert up == pytest.approx([0.0, 0.0, 1.0], abs=1e-9)


def test_psi_grid_spans_the_reach_and_its_ends_carry_the_clipped_psi() -> None:
    lift = LiftConfig()
    grid = psi_grid(6, lift)
    assert [p.psi for p in grid] == pytest.approx(np.linspace(lift.turn_min, lift.turn_max, 6))
    assert sum(p.mass for p in grid) == pytest.approx(1.0)
    step = (lift.turn_max - lift.turn_min) / 5
    assert grid[0].mass == pytest.approx((lift.turn_min + step / 2 + math.pi) / (2 * math.pi))
    assert grid[-1].mass == pytest.approx((math.pi - lift.turn_max + step / 2) / (2 * math.pi))
    assert grid[2].mass == pytest.approx(step / (2 * math.pi))


def _row(view: str, weight: float, held: bool, places: list[str]) -> dict:
    grasp = f"{view} | grasp" if held else view
    return {
        "face": "+z",
        "phi_deg": 0.0,
        "weight": weight,
        "aspect_from": view,
        "rho": [0.0, 0.0, 0.0],
        "aspect_to": grasp,
        "aspect_released": view if held else "",
        "aspect_lifted": f"{view} | grasp lifted" if places else (view if held else ""),
        "lifted": bool(places),
        "places": [
            {"psi": psi, "aspect": a, "face": "+z"} for psi, a in zip((-1, 1), places, strict=False)
        ],
    }


def test_chain_masses_are_probabilities_per_action() -> None:
    psis = [PsiPoint(-1, 0.25), PsiPoint(1, 0.75)]
    rows = [
        _row("A", 0.5, held=True, places=["B", "A"]),
        _row("A", 0.25, held=False, places=[]),
        _row("C", 0.25, held=True, places=[]),  # held, but the lift did not
    ]
    samples, mass, grasped, lifted = chain_samples(rows, psis)
    for action in ("GRASP", "RELEASE", "LIFT", "PLACE"):
        assert sum(m for k, m in mass.items() if k[1] == action) == pytest.approx(1.0)
    assert mass[("A", "GRASP", "A | grasp")] == pytest.approx(0.5)
    assert mass[("A | grasp", "LIFT", "A | grasp lifted")] == pytest.approx(2 / 3)
    assert mass[("A | grasp lifted", "PLACE", "B")] == pytest.approx(0.25)
    assert grasped == {"A | grasp", "C | grasp"} and lifted == {"A | grasp lifted"}
    place = {(r["aspect_from"], r["aspect_to"]): r for r in merge_edges([samples, samples])}
    assert place[("A | grasp lifted", "B")]["n"] == 2  # pooled over the two faces
    assert place[("A | grasp lifted", "B")]["mu"] == [-1.0]


def test_grasps_come_from_the_chains_and_what_follows_a_hold_from_the_outcome_rows() -> None:
    psis = [PsiPoint(-1, 0.25), PsiPoint(1, 0.75)]
    chains = [_row("A", 0.5, held=True, places=["B", "A"]), _row("A", 0.5, held=False, places=[])]
    # The finer rows of the same view: the same hold share, a quarter of its lifts slip.
    outcomes = [dict(_row("A", 0.5 / 4, held=True, places=["B", "A"])) for _ in range(3)]
    outcomes.append(dict(_row("A", 0.5 / 4, held=True, places=[]), aspect_lifted="A"))
    outcomes += [_row("A", 0.5 / 4, held=False, places=[]) for _ in range(4)]
    samples, mass, grasped, lifted = chain_samples(chains, psis, outcomes)
    assert mass[("A", "GRASP", "A | grasp")] == pytest.approx(0.5)
    assert len(samples[("A", "GRASP", "A | grasp")]) == 1  # the chains' grasps only
    assert mass[("A | grasp", "LIFT", "A | grasp lifted")] == pytest.approx(0.75)
    assert mass[("A | grasp", "LIFT", "A")] == pytest.approx(0.25)  # no chain slipped
    assert mass[("A | grasp lifted", "PLACE", "B")] == pytest.approx(0.25)
    assert grasped == {"A | grasp"} and lifted == {"A | grasp lifted"}
    assert chain_samples(chains, psis, chains)[1] == chain_samples(chains, psis)[1]


def test_a_views_hold_mass_comes_from_the_model_and_its_held_chains_share_it() -> None:
    rows = [
        _row("A", 0.3, held=True, places=[]),
        _row("A", 0.3, held=False, places=[]),
        _row("A", 0.3, held=False, places=[]),
        _row("B", 0.1, held=False, places=[]),  # no hold to carry B's: its failures keep it all
    ]
    out = reweighted(rows, {"A": 0.1, "B": 0.5})
    assert [r["weight"] for r in out] == pytest.approx([0.09, 0.405, 0.405, 0.1])


def test_grasp_rule_finds_face_on_from_the_views_that_hold() -> None:
    rows = [dict(_row("A", 1.0, held=True, places=[]), phi_deg=100.0)]
    rows += [dict(_row("C", 1.0, held=False, places=[]), phi_deg=145.0) for _ in range(20)]
    rows += [dict(_row("C", 1.0, held=True, places=[]), phi_deg=145.0)]  # rare: 1 of 21
    rule = GraspRule.of(rows)
    assert math.degrees(rule.face_on) == pytest.approx(10.0)  # 100 degrees, modulo 90
    assert rule.predict("A", math.radians(105), np.array([0.0, 0.0, 0.0])) == "A | grasp"
    assert rule.predict("A", math.radians(120), np.array([0.0, 0.0, 0.0])) == "A"
    assert rule.predict("C", math.radians(145), np.array([0.0, 0.0, 0.0])) == "C | grasp"
    assert rule.predict("C", math.radians(145), np.array([0.05, 0.0, 0.0])) == "C"


def test_lift_score_counts_heavy_transitions_and_orbit_error_per_face() -> None:
    masses = Masses(
        {("a", "ORBIT", "b"): 0.5, ("c", "ORBIT", "d"): 0.005, ("b", "GRASP", "b"): 0.02},
        {("a", "b"): "+z", ("c", "d"): "+x"},
    )
    made = [("a", "ORBIT", "b"), ("x", "ORBIT", "y"), ("b", "GRASP", "b"), ("c", "ORBIT", "d")]
    assert first_found(made, masses.heavy()) == [1, 1, 2, 2]
    score = lift_score(masses, made, [2, 4], {("a", "b"): 1.0, ("c", "d"): -1.0}, {("a", "b"): 1.5})
    assert score.heavy_edges == 2 and score.heavy_found == (1, 2) and not score.missing_heavy
    assert score.face_orbit_error == pytest.approx({"+z": 0.5, "+x": math.pi})
    assert score.face_orbit_edges == {"+z": 1, "+x": 1}


@pytest.mark.slow
def test_reduced_build_on_two_faces(tmp_path: Path) -> None:
    design = LiftDesign((3, 1, 1), 1, 3, 4, ("+z", "+x"), map_grid=(2, 2))
    summary = build_lift(tmp_path, 0, 9.0, 6, design, progress=False)
    truth = read_truth(tmp_path)
    assert truth.actions == ("ORBIT", "GRASP", "LIFT", "PLACE")
    masses = read_masses(tmp_path)
    faces = set(masses.orbit_face.values())
    assert faces == {"+z", "+x"} and summary["faces"] == ["+z", "+x"]
    # With +x up tag 0 is on top: every view of that face shows it.
    assert all("ARtag:0" in s for (s, _), f in masses.orbit_face.items() if f == "+x")
    actions = {k[1] for k in masses.mass}
    assert actions == {"ORBIT", "GRASP", "RELEASE", "LIFT", "PLACE"}
    assert summary["edges"] == truth.edges.num_rows == len(masses.mass)
    assert summary["edges_of_mass_min"] == len(masses.heavy())
    chains = [
        json.loads(line) for line in (tmp_path / "lift_chains.jsonl").read_text().splitlines()
    ]
    assert any(p["face"] != r["face"] for r in chains for p in r["places"])  # PLACE turns it
    lift_map = [json.loads(line) for line in (tmp_path / "lift_map.jsonl").read_text().splitlines()]
    assert summary["lift_map_grid"] == [2, 2] and summary["lift_map_chains"] == len(lift_map)
    assert sorted({r["delta_deg"] for r in lift_map}) == [-6.0, 0.0, 6.0]
    assert len(lift_map) == 12 and {len(r["aspect_from"].split()) for r in lift_map} == {2}
    validation = summary["chain_validation"]
    assert validation["executed"]["GRASP"] == 8
    assert 0.0 <= validation["agreement"] <= 1.0
