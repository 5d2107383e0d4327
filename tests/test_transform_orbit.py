"""A full turn of ORBITs about the perceived centre gives the aspect cycle the cube's geometry
predicts (docs/perception.md, "Aspects around the cube")."""

from __future__ import annotations

import pytest

from collect.config import NoiseConfig, WorldConfig
from collect.world import World
from lab.aspect_survey import aspect_widths, orbit_survey
from transform import EMPTY_VISUAL


def single(k: int) -> str:
    return f"ARtag:{k} ARtag:4"


def double(k: int) -> str:
    # Orbiting with positive theta the robot goes anticlockwise (seen from above) around the
    # cube: tag k is on the left of tag k+1 while both are in view, and the top tag is last.
    return f"ARtag:{k} ARtag:{(k + 1) % 4} ARtag:4"


@pytest.fixture(scope="module")
def survey():
    world = World(WorldConfig(noise=NoiseConfig(enabled=False)), seed=2)
    points = orbit_survey(world, steps=72, step_deg=5.0)
    world.close()
    return points


def test_every_view_is_one_of_the_eight_expected_aspects(survey):
    expected = {single(k) for k in range(4)} | {double(k) for k in range(4)}
    assert {p.aspect for p in survey} == expected
    assert EMPTY_VISUAL not in {p.aspect for p in survey}


def test_aspects_agree_with_the_faces_turned_to_the_camera(survey):
    for point in survey:
        shown = {int(token.split(":")[1]) for token in point.aspect.split()}
        facing = {k for k, c in point.cosines.items() if c > 0.35}
        away = {k for k, c in point.cosines.items() if c <= 0.0}
        assert facing <= shown and not (shown & away), (point, shown)
        assert 4 in shown  # the camera at 0.85 m always sees the top at 1 m


def test_the_cycle_alternates_single_and_double_face_views(survey):
    widths = aspect_widths(survey)
    cycle = [aspect for aspect, *_ in widths]
    start = cycle.index(single(0))
    cycle = cycle[start:] + cycle[:start]
    assert cycle == [
        single(0),
        double(0),
        single(1),
        double(1),
        single(2),
        double(2),
        single(3),
        double(3),
    ]
    assert sum(w for *_, w in widths) == pytest.approx(360.0, abs=0.5)
    for aspect, _, _, width in widths:
        # Geometry: a side tag is decodable to ~72 deg off its normal, so one face alone is seen
        # over ~2 x (90 - 72) = 36 deg and two faces over ~54 deg; one 5-deg sample either way.
        low, high = (25.0, 47.0) if aspect.count("ARtag") == 2 else (43.0, 62.0)
        assert low <= width <= high, (aspect, width)
