"""The lift map: its grid, the cube's symmetry turning the map view's outcomes into another
view's, the rows the truth predicts from, and (slow) the symmetry against the simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analyze.truth.lift_grid import Chains
from analyze.truth.lift_map import (
    DELTAS_DEG,
    Relabel,
    map_rhos,
    predictive_rows,
    single_face,
    symmetric,
)
from analyze.truth.resting import psi_grid
from collect.config import WorldConfig


def test_the_map_grid_spans_x_and_z_of_the_grasp_box_at_the_middle_y() -> None:
    box = WorldConfig()
    rhos = map_rhos((3, 2))
    assert len(rhos) == 6
    xs, zs = sorted({r[0] for r in rhos}), sorted({r[2] for r in rhos})
    assert xs == pytest.approx([box.grasp_low[0], 0.0, box.grasp_high[0]])
    assert zs == pytest.approx([box.grasp_low[2], box.grasp_high[2]])
    assert {r[1] for r in rhos} == {0.0}


def test_the_identity_turn_changes_nothing() -> None:
    same = Relabel.between("ARcube", (0, 4), (0, 4))
    assert same.tags == {k: k for k in range(6)}
    assert all(f == g for f, g in same.faces.items())


def test_a_quarter_turn_about_the_vertical_moves_every_side_one_face_on() -> None:
    # ARcube: tag k on face k (0 +x, 1 +y, 2 -x, 3 -y, 4 top, 5 bottom).
    turn = Relabel.between("ARcube", (0, 4), (1, 4))
    assert turn.tags == {0: 1, 1: 2, 2: 3, 3: 0, 4: 4, 5: 5}
    assert turn.faces == {"+x": "+y", "+y": "-x", "-x": "-y", "-y": "+x", "+z": "+z", "-z": "-z"}
    assert turn.aspect("ARtag:0 ARtag:4 | grasp lifted") == "ARtag:1 ARtag:4 | grasp lifted"
    assert turn.aspect("ARtag:4 ARtag:2") == "ARtag:4 ARtag:3"
    assert turn.aspect("") == "" and turn.aspect("UNKNOWN") == "UNKNOWN"


def test_a_turn_onto_another_face_takes_the_map_view_to_that_view() -> None:
    turn = Relabel.between("ARcube", (0, 4), (4, 2))  # -x up (tag 2), the old top in front
    assert turn.aspect("ARtag:0 ARtag:4") == "ARtag:4 ARtag:2"
    assert turn.faces["+z"] == "-x"  # the map's top face is this view's top face
    assert sorted(turn.tags.values()) == list(range(6))


def test_single_face_reads_front_and_top_of_a_two_tag_view_only() -> None:
    assert single_face("ARtag:0 ARtag:4") == (0, 4)
    assert single_face("ARtag:0 ARtag:1 ARtag:4") is None
    assert single_face("ARtag:0 ARtag:4 | grasp") is None
    assert single_face("UNKNOWN") is None


def test_only_a_cube_with_a_tag_on_every_face_is_symmetric() -> None:
    assert symmetric("ARcube") and symmetric("ARcube-mirror")
    assert not symmetric("ARbox") and not symmetric("ARslab") and not symmetric("ARcube-sparse")


def _chain(view: str, phi_deg: float, lifted: str) -> dict:
    return {
        "face": "+x",
        "phi_deg": phi_deg,
        "weight": 0.1,
        "aspect_from": view,
        "rho": [0.0, 0.0, 0.0],
        "aspect_to": f"{view} | grasp",
        "aspect_released": view,
        "aspect_lifted": lifted,
        "lifted": True,
        "places": [{"psi": 0.35, "aspect": view, "face": "+x"}],
    }


def test_predictive_rows_turn_the_map_to_each_single_face_view_at_its_face_on() -> None:
    lift_map = [
        dict(_chain("ARtag:0 ARtag:4", 10.0 + d, f"ARtag:{t} | grasp lifted"), delta_deg=d)
        for d, t in zip(DELTAS_DEG, (0, 4, 0), strict=True)
    ]
    for row in lift_map:
        row["places"] = [{"psi": 0.35, "aspect": "ARtag:4 ARtag:2", "face": "-x"}]
    corner = _chain("ARtag:1 ARtag:4 ARtag:0", 45.0, "ARtag:1 ARtag:4 ARtag:0 | grasp lifted")
    # +x up (tag 0 on top): a view 90 degrees on from face-on 10 shows tag 4 in front.
    view = _chain("ARtag:4 ARtag:0", 95.0, "x")
    rows = predictive_rows([corner, view], lift_map, math.radians(10.0))
    assert rows[0] is corner  # a two-face view keeps its chains
    turned = rows[1:]
    assert [r["phi_deg"] for r in turned] == pytest.approx([100.0 + d for d in DELTAS_DEG])
    assert {r["aspect_from"] for r in turned} == {"ARtag:4 ARtag:0"}
    assert [r["weight"] for r in turned] == pytest.approx([view["weight"] / 3] * 3)
    assert [r["aspect_lifted"] for r in turned] == [
        "ARtag:4 | grasp lifted",
        "ARtag:0 | grasp lifted",
        "ARtag:4 | grasp lifted",
    ]
    # The map's PLACE brought its back face up (-x, opposite tag 0 in front); here the face
    # opposite the front tag 4's +z is -z, and the old top (tag 0) is in front.
    assert turned[0]["places"][0]["face"] == "-z"
    assert turned[0]["places"][0]["aspect"] == "ARtag:0 ARtag:5"
    assert predictive_rows([corner, view], lift_map, 0.0, "ARbox") == [corner, view]
    assert predictive_rows([corner, view], [], 0.0) == [corner, view]


@pytest.mark.slow
def test_a_turned_map_chain_is_what_the_simulator_does_from_that_view() -> None:
    """Two chains of the map view (a lift that keeps both tags, one that swings a tag out) turned
    to the opposite single-face view equal those executed there (noise off, world seed 0)."""
    rhos = [(0.0, 0.0, 0.04), (0.09, 0.0, -0.02)]
    chains = Chains(0, "+z", psi_grid(2), progress=False, total=4)
    try:
        sim = chains.observer.world.sim
        w, _, _, z = sim.data.qpos[sim.ix.cube_qpos + 3 : sim.ix.cube_qpos + 7]
        face_on = 2.0 * math.atan2(z, w)  # the base on face +x's normal (simulator truth)
        chains.from_start(face_on, 1.0, rhos)
        chains.from_start(face_on + math.pi, 1.0, rhos)
    finally:
        chains.close()
    here, there = chains.rows[: len(rhos)], chains.rows[len(rhos) :]
    source, target = single_face(here[0]["aspect_from"]), single_face(there[0]["aspect_from"])
    assert source and target and source != target
    turn = Relabel.between("ARcube", source, target)
    assert here[1]["aspect_lifted"].count("ARtag") == 1  # the swing: one tag left the view
    for mine, theirs in zip(here, there, strict=True):
        mapped = turn.row(mine, theirs["phi_deg"])
        for key in ("aspect_to", "aspect_released", "aspect_lifted", "lifted"):
            assert mapped[key] == theirs[key]
        assert [(p["aspect"], p["face"]) for p in mapped["places"]] == [
            (p["aspect"], p["face"]) for p in theirs["places"]
        ]
        assert np.allclose(mine["rho"], theirs["rho"])
