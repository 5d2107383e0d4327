"""What the recording shows of the ATG: layout around the cube, the edge table, the value image."""

from __future__ import annotations

import io
import math

import numpy as np
from PIL import Image

from collect._atg_view import (
    GRASP_OFFSET,
    AtgEdge,
    AtgSnapshot,
    edge_drawing,
    edge_table,
    edge_width,
    face_up,
    layout,
    node_order,
    q_matrix,
    q_matrix_png,
    ring_centres,
    short_label,
    side_azimuths,
)

SIDES = ["ARtag:0 ARtag:4", "ARtag:0 ARtag:1 ARtag:4", "ARtag:1 ARtag:4", "ARtag:3 ARtag:0 ARtag:4"]


def _azimuth(xy: tuple[float, float]) -> float:
    x, y = xy
    return math.degrees(math.atan2(-y, x)) % 360  # the graph view's y points down


def test_visual_aspects_sit_on_a_circle_in_their_order_around_the_cube() -> None:
    pos = layout(SIDES)
    assert [round(_azimuth(pos[a])) for a in SIDES] == [0, 45, 90, 315]
    radii = {round(math.hypot(*pos[a]), 6) for a in SIDES}
    assert len(radii) == 1  # one circle
    assert node_order(reversed(SIDES)) == SIDES[:3] + SIDES[3:]


def test_a_grasp_aspect_sits_just_outside_its_visual_aspect() -> None:
    visual, grasp = "ARtag:1 ARtag:4", "ARtag:1 ARtag:4 | grasp"
    pos = layout([visual, grasp, "ARtag:0 ARtag:4"])
    assert round(_azimuth(pos[grasp])) == round(_azimuth(pos[visual])) == 90
    assert math.hypot(*pos[grasp]) > math.hypot(*pos[visual])
    assert node_order([grasp, visual]) == [visual, grasp]


def test_aspects_that_would_coincide_are_spread_apart() -> None:
    # Same side faces, no top tag, or no side face at all: every node gets a place of its own.
    nodes = ["ARtag:0", "ARtag:0 ARtag:5", "ARtag:4", "-", "ARtag:4 | grasp", "- | grasp"]
    pos = layout(nodes)
    assert len({(round(x, 3), round(y, 3)) for x, y in pos.values()}) == len(nodes)


def test_the_upright_faces_azimuths_are_the_cubes() -> None:
    assert side_azimuths(4) == {0: 0.0, 1: 90.0, 2: 180.0, 3: 270.0}
    # Tag 0 up: counter-clockwise about +x from +y (1) to +z (4), -y (3) and -z (5).
    assert side_azimuths(0) == {1: 0.0, 3: 180.0, 4: 90.0, 5: 270.0}


def test_once_lifted_each_aspect_sits_on_the_circle_of_the_face_on_top() -> None:
    upright = ["ARtag:0 ARtag:4", "ARtag:0 ARtag:1 ARtag:4", "ARtag:1 ARtag:4 | grasp"]
    turned = ["ARtag:4 ARtag:0", "ARtag:1 ARtag:4 ARtag:0", "ARtag:4 ARtag:0 | grasp lifted"]
    before = layout(upright)
    after = layout(upright + turned)
    assert all(after[a] == before[a] for a in upright)  # the upright circle stays where it is
    assert face_up("ARtag:1 ARtag:4 ARtag:0") == 0 and face_up("ARtag:4") == 4
    centres = ring_centres(upright + turned)
    assert list(centres) == [4, 0]
    cx, cy = centres[0]
    rel = {a: (after[a][0] - cx, after[a][1] - cy) for a in turned}
    # Tag 4 is at azimuth 90 deg while tag 0 is up; the corner of tags 1 and 4 at 45 deg.
    assert round(_azimuth(rel["ARtag:4 ARtag:0"])) == 90
    assert round(_azimuth(rel["ARtag:1 ARtag:4 ARtag:0"])) == 45
    lifted = rel["ARtag:4 ARtag:0 | grasp lifted"]
    assert math.hypot(*lifted) > math.hypot(*rel["ARtag:4 ARtag:0"]) + GRASP_OFFSET
    # Without a lifted aspect the cube was never turned: every aspect is upright.
    assert ring_centres(upright + turned[:2]) == {4: (0.0, 0.0)}
    order = node_order(upright + turned)
    assert order[: len(upright)] == node_order(upright)  # the upright face's rows first


def test_short_labels() -> None:
    assert short_label("ARtag:3 ARtag:0 ARtag:4 | grasp") == "3 0 4 +G"
    assert short_label("-") == "-"


def _snapshot() -> AtgSnapshot:
    a, b, g = SIDES[0], SIDES[2], "ARtag:0 ARtag:4 | grasp"
    edges = (
        AtgEdge(a, "ORBIT", b, 3, (1.57,), 0.4),
        AtgEdge(a, "GRASP", g, 1, (0.01, -0.02, 0.05), 0.9),
        AtgEdge(g, "RELEASE", a, 1, (), 0.2),
        AtgEdge(b, "ORBIT", a, 2, (-1.6,), 0.005),
    )
    return AtgSnapshot(step=7, nodes=(a, b, g), edges=edges, visits=(4, 2, 1), current=a)


def test_edge_table_lists_the_current_aspects_out_edges_by_value() -> None:
    text = edge_table(_snapshot())
    rows = [line for line in text.splitlines() if line.startswith("| GRASP") or "| ORBIT" in line]
    assert rows[0].startswith("| GRASP | 0 4 +G | 1 |")  # f 0.9 first
    assert rows[1].startswith("| ORBIT | 1 4 | 3 | θ = +1.57 rad | 0.400")
    assert len(rows) == 2  # only the out-edges of the current aspect
    assert "acted from here 4 times" in text


def test_value_matrix_is_fig2s_layout_and_renders() -> None:
    rows, cols, values = q_matrix(_snapshot())
    assert rows == [SIDES[0], "ARtag:0 ARtag:4 | grasp", SIDES[2]]
    assert [a for a, _ in cols] == ["ORBIT", "ORBIT", "GRASP", "RELEASE"]
    assert values[0, cols.index(("GRASP", "ARtag:0 ARtag:4 | grasp"))] == 0.9
    assert np.isnan(values[1, 0])  # no such edge
    assert np.count_nonzero(~np.isnan(values)) == 4
    image = Image.open(io.BytesIO(q_matrix_png(_snapshot())))
    assert image.format == "PNG" and image.width > 100 and image.height > 100


def test_weighted_drawing_has_an_arrow_per_edge_and_a_loop_per_self_edge() -> None:
    snap = _snapshot()
    a = snap.nodes[0]
    loop = AtgEdge(a, "GRASP", a, 4, (0.0, 0.0, 0.0), 0.05)
    snap = AtgSnapshot(snap.step, snap.nodes, snap.edges + (loop,), snap.visits, snap.current)
    drawing = edge_drawing(snap)
    assert len(drawing.origins) == len(drawing.vectors) == 4 and len(drawing.loops) == 1
    # a -> b and b -> a run side by side, not on top of each other
    starts = {tuple(np.round(o, 3)) for o in drawing.origins}
    assert len(starts) == 4
    assert drawing.arrow_radii[0] > drawing.arrow_radii.min()  # n = 3 is wider than n = 1
    assert drawing.loop_radii[0] == edge_width(4) > edge_width(1)
    assert not np.array_equal(drawing.arrow_colors[0], drawing.arrow_colors[-1])  # f 0.4 vs 0.005
