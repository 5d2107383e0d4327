"""What decides a GRASP (lab.grasp_map, docs/world.md): the view angle off face-on.

Face-on (delta 0) the hands press two faces square to the squeeze and the grasp holds; in a
two-face view (delta 30) they press faces slanted to it and it fails, leaving the cube in place;
exactly corner-on (delta 45) they press the two vertical edges, and only a grasp through the
centre (x = 0) holds.
"""

from __future__ import annotations

from lab.grasp_map import grasp_map, markdown


def test_the_view_angle_decides_whether_a_grasp_holds() -> None:
    rhos = [(0.0, 0.0, 0.0), (0.05, 0.0, 0.0)]
    outcomes = grasp_map([0.0, 30.0, 45.0], rhos)
    got = {(round(o.delta_deg), o.rho[0]): o.reason for o in outcomes}
    assert got[(0, 0.0)] == "held" and got[(0, 0.05)] == "held"
    assert got[(30, 0.0)] != "held" and got[(30, 0.05)] != "held"
    assert got[(45, 0.0)] == "held" and got[(45, 0.05)] != "held"
    assert max(o.moved_mm for o in outcomes) < 1.0  # failing or not, the cube stays put
    table = markdown(outcomes, [0.0, 0.05])
    assert table.splitlines()[2].startswith("| 0 | H | H |")
