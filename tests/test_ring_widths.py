"""`python -m lab ring-widths`: the rings' arc widths against the poses' (lab/ring_widths.py)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from atglab.parts import read_table
from lab.__main__ import main as lab_main
from lab.ring_widths import (
    Comparison,
    boundary,
    compare,
    first_arc,
    markdown,
    object_bearings,
    pose_widths,
    read_run,
)
from learn.library import ObjectModel, Provenance, write_model
from learn.ring import Ring

# The ARcube's arcs in order of increasing bearing (the session-12 rings'), +x/+y pair first.
CUBE = (
    "ARtag:0 ARtag:1 ARtag:4",
    "ARtag:1 ARtag:4",
    "ARtag:1 ARtag:2 ARtag:4",
    "ARtag:2 ARtag:4",
    "ARtag:2 ARtag:3 ARtag:4",
    "ARtag:3 ARtag:4",
    "ARtag:3 ARtag:0 ARtag:4",
    "ARtag:0 ARtag:4",
)
CUBE_TAGS = {"+x": 0, "+y": 1, "-x": 2, "-y": 3, "+z": 4, "-z": 5}


def _deg(values) -> np.ndarray:
    return np.radians(np.asarray(values, dtype=float))


# ------------------------------------------------------------------ pure logic
def test_boundary_goes_where_the_fewest_observations_are_misplaced() -> None:
    # The lower arc's 12 deg is a flicker deep in the upper arc: the boundary stays in the gap
    # 3..5 (1 wrong), not after 12 (2 wrong) nor at the arcs' mean midpoint (~0.4 deg).
    lower = _deg([-30, -20, -10, -2, 3, 12])
    upper = _deg([5, 8, 15, 25])
    assert math.degrees(boundary(lower, upper)) == pytest.approx(4.0)
    # Equally good gaps (-2..1 and 3..5, one wrong each): the middle of the span they bound.
    assert math.degrees(boundary(_deg([-30, -20, -2, 3]), _deg([1, 5, 8]))) == pytest.approx(1.5)


def test_boundary_wraps_round_plus_minus_180() -> None:
    lower = _deg([-30, -20, -10, -2, 3, 12]) + math.pi
    upper = _deg([5, 8, 15, 25]) + math.pi
    got = math.degrees(boundary(lower, upper))
    assert got == pytest.approx(-176.0)  # 184 deg, wrapped
    with pytest.raises(ValueError, match="both arcs"):
        boundary(np.array([]), upper)


def _labelled(widths_deg, origin_deg: float, step_deg: float = 0.5):
    """Bearings every step round the circle (offset half a step), labelled by their true arc of
    a ring whose arc 0 starts at `origin_deg`, with one flicker across every boundary."""
    labels = [f"a{i}" for i in range(len(widths_deg))]
    edges = origin_deg + np.concatenate([[0], np.cumsum(widths_deg)])
    phi = np.arange(step_deg / 2, 360, step_deg)
    arc = np.searchsorted(edges, np.mod(phi - origin_deg, 360) + origin_deg, side="right") - 1
    aspects = [labels[i] for i in arc]
    for i, e in enumerate(edges[1:-1], start=1):  # arc i seen 0.75 deg inside arc i - 1
        j = int(np.argmin(np.abs(np.mod(phi - (e - 0.75) + 180, 360) - 180)))
        aspects[j] = labels[i]
    return labels, _deg(phi), aspects


def test_pose_widths_recover_a_ring_across_the_wrap_and_sum_to_360() -> None:
    widths = [50.0, 40.0, 60.0, 30.0, 70.0, 110.0]
    labels, phi, aspects = _labelled(widths, origin_deg=160.0)  # arc 0 crosses +-180
    got = np.degrees(pose_widths(labels, phi, aspects + []))
    assert got.sum() == pytest.approx(360.0, abs=1e-9)
    assert got == pytest.approx(widths, abs=0.51)  # half a step: the grid's resolution
    # Other aspects (a grasp aspect) are left out; an arc never observed is an error.
    extra = np.concatenate([phi, _deg([161.0])])
    again = np.degrees(pose_widths(labels, extra, [*aspects, "a0 | grasp"]))
    assert again == pytest.approx(got)
    with pytest.raises(ValueError, match="'a9'"):
        pose_widths([*labels, "a9"], phi, aspects)


def test_comparison_starts_at_the_plus_x_plus_y_pair_and_its_rms_is_right() -> None:
    # A ring stored from another arc on: its +x/+y pair sits at index 2.
    labels = CUBE[6:] + CUBE[:6]
    assert first_arc(labels, CUBE_TAGS) == 2
    assert first_arc(labels, {"+x": 0, "-x": 2}) == 0  # no +y tag: the ring's own first arc
    true = [52.0, 38.0] * 4
    lab_order = true[6:] + true[:6]
    names, phi, aspects = _labelled(lab_order, origin_deg=-45.0, step_deg=0.25)
    aspects = [labels[int(a[1:])] for a in aspects]
    ring = _deg(np.array(lab_order) + [2, -2, 1, -1, 0, 0, 0, 0])
    row = compare("ARcube", 1, labels, ring, phi, aspects, CUBE_TAGS)
    assert row.labels == CUBE
    assert row.from_poses == pytest.approx(true, abs=0.26)
    assert row.from_ring == pytest.approx(np.array(true) + [1, -1, 0, 0, 0, 0, 2, -2])
    errors = np.array(row.from_ring) - np.array(row.from_poses)
    assert row.errors == pytest.approx(errors)
    assert row.rms == pytest.approx(math.sqrt(np.mean(errors**2)))
    assert row.rms == pytest.approx(math.sqrt(10 / 8), abs=0.15)
    table = markdown([row, compare("ARcube-sparse", 3, None, None, phi, aspects, {})])
    assert "| ARcube-sparse | 3 | no ring | | | |" in table
    assert f"| {row.rms:.2f} |" in table.splitlines()[2]


def test_object_bearings_are_in_the_object_frame() -> None:
    # The object turned 90 deg about z: the base on the world's +y side faces its +x face.
    quarter = [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]
    got = object_bearings(
        np.array([[1.0, 2.0], [0.0, 1.0]]),
        np.array([[1.0, 1.0, 0.145], [1.0, 1.0, 0.145]]),
        np.array([quarter, quarter]),
    )
    assert np.degrees(got) == pytest.approx([0.0, 90.0], abs=1e-9)


# ------------------------------------------------------------------ the CLI on a real run
def _models(root: Path, run: Path, ring: Ring | None, obj: str = "ARcube") -> Path:
    """A library folder holding one object's model (learn.library's own writer)."""
    p = Provenance(run.name, obj, "imsl", "meanvar", "diffvar", 3, 20, "test", "test")
    write_model(root, ObjectModel((p,), (("ARtag:0 ARtag:4", 1),), (), ring, "hand-made"))
    return root


def test_a_real_runs_bearings_match_its_aspects(short_orbit_run: Path) -> None:
    obs = read_run(short_orbit_run)
    assert obs.object == "ARcube" and len(obs.aspects) == 21  # step -1 and 20 actions
    assert len(read_table(short_orbit_run, "poses")) == 21
    # A one-face view of face +x (0 deg), +y (90), -x (180), -y (-90): its bearing is near it.
    for label, face in (("ARtag:0", 0), ("ARtag:1", 90), ("ARtag:2", 180), ("ARtag:3", -90)):
        seen = [
            b for b, a in zip(obs.bearings, obs.aspects, strict=True) if a == f"{label} ARtag:4"
        ]
        off = np.degrees(np.angle(np.exp(1j * (np.array(seen) - math.radians(face)))))
        assert np.all(np.abs(off) < 30), (label, off)


def test_cli_compares_the_stored_ring_and_writes_md_and_csv(
    short_orbit_run: Path, tmp_path: Path, capsys
) -> None:
    widths = [53.0, 37.0] * 4
    starts = tuple(float(s) for s in np.radians(np.concatenate([[0], np.cumsum(widths)[:-1]])))
    models = _models(tmp_path / "models", short_orbit_run, Ring(CUBE, starts, 0.01))
    out = tmp_path / "out" / "widths.md"
    argv = ["ring-widths", str(short_orbit_run), "--models", str(models), "--out", str(out)]
    assert lab_main(argv) == 0
    printed = capsys.readouterr().out
    assert out.read_text() == printed and printed.startswith("| object | runs |")
    rows = list(csv.DictReader(out.with_suffix(".csv").open()))
    assert [r["aspect"] for r in rows] == list(CUBE)
    assert [float(r["ring_deg"]) for r in rows] == pytest.approx(widths, abs=1e-3)
    poses = [float(r["from_poses_deg"]) for r in rows]
    assert sum(poses) == pytest.approx(360.0, abs=0.01)
    for r in rows:
        assert float(r["error_deg"]) == pytest.approx(
            float(r["ring_deg"]) - float(r["from_poses_deg"]), abs=2e-3
        )
    rms = math.sqrt(np.mean([float(r["error_deg"]) ** 2 for r in rows]))
    assert f"| {rms:.2f} |" in printed


def test_cli_reports_no_ring_and_bad_input_in_one_line(
    short_orbit_run: Path, tmp_path: Path, capsys
) -> None:
    models = _models(tmp_path / "models", short_orbit_run, None)
    assert lab_main(["ring-widths", str(short_orbit_run), "--models", str(models)]) == 0
    assert "| ARcube | 1 | no ring | | | |" in capsys.readouterr().out
    out = tmp_path / "widths.md"
    not_a_run = tmp_path / "empty"
    not_a_run.mkdir()
    other = _models(tmp_path / "other", short_orbit_run, None, obj="ARbox")
    for argv, named in (
        ([str(not_a_run), "--models", str(models)], str(not_a_run)),
        ([str(short_orbit_run), "--models", str(other)], str(other / "ARcube")),
        ([str(short_orbit_run), str(short_orbit_run), "--models", str(models)], "given twice"),
    ):
        assert lab_main(["ring-widths", *argv, "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and named in err, err
        assert not out.exists()


def test_comparison_without_a_ring_has_no_rms() -> None:
    assert math.isnan(Comparison("ARcube-sparse", 3, 0, note="no ring").rms)
