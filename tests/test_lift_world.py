"""The offline lift world (analyze.truth.lift_world) on a hand-made two-face lift truth, and
`lab lift-offline` on it: the chains' outcomes, the face a PLACE turns up, a slipped lift."""

import json
import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from analyze.truth.ground_truth import TruthError
from analyze.truth.lift_world import LiftWorld, load_lift
from analyze.truth.tables import GT_MASS
from atglab.parts import write_part
from lab.__main__ import main as lab_main
from learn import Learner, LearnerConfig, closed_loop

ACTIONS = ("ORBIT", "GRASP", "LIFT", "PLACE")

HOLD = np.array([0.0, 0.0, 0.0])  # face-on, low: the view-angle model holds
HIGH = np.array([0.0, 0.0, 0.2])  # above the hold window: fails


def _chain(view, phi, rho, held, lifted=False, places=()):
    return {
        "face": "+z",
        "aspect_from": view,
        "phi_deg": phi,
        "rho": list(rho),
        "aspect_to": f"{view} | grasp" if held else view,
        "aspect_released": view if held else "",
        "aspect_lifted": (f"{view} | grasp lifted" if lifted else view) if held else "",
        "lifted": lifted,
        "places": [{"psi": psi, "aspect": a, "face": f} for psi, a, f in places],
        "weight": 0.25,
    }


def _truth(root: Path) -> Path:
    """Face +z: views A, B, C, D at 0, 90, 180, 270 degrees; +x: E, F, G, H. From A a hold lifts
    and PLACE at the low end of the reach turns +x up showing E (at the high end it keeps A);
    from B the lift slips."""
    maps = ["face,phi_deg,aspect"]
    maps += [f"+z,{d},{a}" for d, a in zip((0, 90, 180, -90), "ABCD", strict=True)]
    maps += [f"+x,{d},{a}" for d, a in zip((0, 90, 180, -90), "EFGH", strict=True)]
    places = [(-0.96, "E", "+x"), (0.35, "A", "+z")]
    chains = [
        _chain("A", 0.0, HOLD, True, True, places),
        _chain("A", 0.0, HIGH, False),
        _chain("B", 90.0, HOLD, True, False),
        _chain("B", 90.0, HIGH, False),
    ]
    (root / "aspect_maps.csv").write_text("\n".join(maps) + "\n")
    (root / "lift_chains.jsonl").write_text("\n".join(json.dumps(c) for c in chains) + "\n")
    return root


def _world(tmp_path: Path, at: float) -> LiftWorld:
    world = LiftWorld(load_lift(_truth(tmp_path)), seed=0, noise=False)
    world.reset()
    world(world.aspect, "ORBIT", np.array([at - world.phi]))  # noise off: exactly there
    return world


def test_grasp_lift_and_place_turn_the_face_the_chain_turned(tmp_path: Path) -> None:
    world = _world(tmp_path, 0.0)
    assert world.aspect == "A"
    assert world("A", "GRASP", HIGH) == "A" and world.held is None  # a failure stays
    assert world("A", "GRASP", HOLD) == "A | grasp"
    assert world("A | grasp", "LIFT", np.empty(0)) == "A | grasp lifted" and world.lifted
    assert world("A | grasp lifted", "PLACE", np.array([-3.0])) == "E"  # clipped to -0.96
    assert world.face == "+x" and world.phi == pytest.approx(0.0)  # nearest angle showing E
    assert world("E", "ORBIT", np.array([math.pi / 2])) == "F"  # the new face's map


def test_place_at_the_high_end_keeps_the_face_and_release_lets_go(tmp_path: Path) -> None:
    world = _world(tmp_path, 0.0)
    world("A", "GRASP", HOLD)
    assert world("A | grasp", "RELEASE", np.empty(0)) == "A" and world.held is None
    world("A", "GRASP", HOLD)
    world("A | grasp", "LIFT", np.empty(0))
    assert world("A | grasp lifted", "PLACE", np.array([2.0])) == "A" and world.face == "+z"


def test_a_slipped_lift_is_back_on_the_floor(tmp_path: Path) -> None:
    world = _world(tmp_path, math.pi / 2)
    assert world("B", "GRASP", HOLD) == "B | grasp"
    assert world("B | grasp", "LIFT", np.empty(0)) == "B"
    assert world.held is None and not world.lifted
    assert world("B", "ORBIT", np.array([math.pi / 2])) == "C"


def test_actions_out_of_their_state_are_refused(tmp_path: Path) -> None:
    world = _world(tmp_path, 0.0)
    for action, rho in (("PLACE", [0.0]), ("LIFT", []), ("RELEASE", [])):
        with pytest.raises(ValueError, match=f"{action} is not available"):
            world("A", action, np.array(rho))
    world("A", "GRASP", HOLD)
    with pytest.raises(ValueError, match="ORBIT is not available"):
        world("A | grasp", "ORBIT", np.array([0.1]))


def test_a_folder_without_the_lift_files_is_a_truth_error(tmp_path: Path) -> None:
    with pytest.raises(TruthError, match="aspect_maps.csv"):
        load_lift(tmp_path)


def test_lab_lift_offline_runs_both_policies_and_is_deterministic(tmp_path: Path) -> None:
    truth = _truth(tmp_path)
    # Every transition of the hand-made truth is of mass >= 1 %: a tiny gt_mass for the count.

    keys = [("+z", "A", "GRASP", "A | grasp", 0.5), ("+x", "E", "ORBIT", "F", 0.25)]
    names = ("face", "aspect_from", "action", "aspect_to", "mass")
    rows = [dict(zip(names, k, strict=True)) for k in keys]
    write_part(truth, "gt_mass", 0, pa.Table.from_pylist(rows, schema=GT_MASS), schema=GT_MASS)
    outs = []
    for k in range(2):
        out = tmp_path / f"table{k}.md"
        argv = ["lift-offline", "--truth", str(truth), "--seeds", "3", "--budget", "200"]
        assert lab_main([*argv, "--out", str(out), "--quiet"]) == 0
        outs.append(out.read_text())
    assert outs[0] == outs[1]
    assert "| imsl |" in outs[0] and "| random |" in outs[0] and "random 600" in outs[0]
    assert lab_main(["lift-offline", "--truth", str(tmp_path / "none"), "--quiet"]) == 2


def test_a_single_face_view_lifts_and_places_as_the_lift_map_turned_to_it(tmp_path: Path) -> None:
    """The map's rows are of view 0-4; from view 1-4 a quarter turn on they answer with every
    tag (and the face on top) turned: the swing far off the centre, a turn at the low end."""
    front, side = "ARtag:0 ARtag:4", "ARtag:1 ARtag:4"
    maps = ["face,phi_deg,aspect", f"+z,0,{front}", f"+z,90,{side}", "+z,180,ARtag:2 ARtag:4"]
    maps += ["+z,-90,ARtag:3 ARtag:4", "-y,0,ARtag:4 ARtag:3"]
    chains = [_chain(front, 0.0, HOLD, True, True), _chain(side, 90.0, HOLD, True, True)]
    swing = np.array([0.09, 0.0, 0.0])
    lift_map = [
        dict(_chain(front, 0.0, HOLD, True, True, [(-0.96, front, "+z")]), delta_deg=0.0),
        dict(
            _chain(front, 0.0, swing, True, True, [(-0.96, "ARtag:4 ARtag:2", "-x")]),
            aspect_lifted="ARtag:4 | grasp lifted",
            delta_deg=0.0,
        ),
    ]
    (tmp_path / "aspect_maps.csv").write_text("\n".join(maps) + "\n")
    for name, rows in (("lift_chains.jsonl", chains), ("lift_map.jsonl", lift_map)):
        (tmp_path / name).write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    world = LiftWorld(load_lift(tmp_path), seed=0, noise=False)
    world.reset()
    world(world.aspect, "ORBIT", np.array([math.pi / 2 - world.phi]))
    assert world.aspect == side
    assert world(side, "GRASP", swing) == f"{side} | grasp"
    assert world(f"{side} | grasp", "LIFT", np.empty(0)) == "ARtag:4 | grasp lifted"
    assert world("ARtag:4 | grasp lifted", "PLACE", np.array([-1.5])) == "ARtag:4 ARtag:3"
    assert world.face == "-y"
    world.reset()
    world(world.aspect, "ORBIT", np.array([math.pi / 2 - world.phi]))
    world(side, "GRASP", HOLD)
    assert world(f"{side} | grasp", "LIFT", np.empty(0)) == f"{side} | grasp lifted"


def test_the_loop_places_a_lifted_cube_whose_aspect_does_not_show_the_load(tmp_path: Path) -> None:
    """A lift that held but was perceived without its load answers a visual aspect; the loop
    reads the world's hands, so the learner PLACEs rather than ORBITs a held cube."""
    world = _world(tmp_path, 0.0)
    world.data.chains["+z"][0]["aspect_lifted"] = "A"  # lifted, no `| grasp lifted`
    world("A", "GRASP", HOLD)
    assert world("A | grasp", "LIFT", np.empty(0)) == "A" and world.hands() == (True, True)
    learner = Learner(LearnerConfig(policy="random"), "meanvar", ACTIONS, seed=0)
    turn = next(iter(closed_loop(learner, world, "A", 1)))
    assert turn.selection.action == "PLACE" and world.hands() == (False, False)
