"""The simulator's truth about the tags, and the survey of aspects around the cube.

`python -m lab aspect-survey` prints the orbit-aspect table of docs/perception.md ("Aspects around
the cube"): a full turn of ORBITs about the perceived centre, noise off, seed 0. The truth helpers
(`tag_truth`, `facing_cosines`, `bearing`, `head_on_theta`) read the simulator's object pose: for
checking perception in tests and studies, never for control.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from atglab.angles import wrap_scalar as wrap
from collect.config import NoiseConfig, WorldConfig
from collect.observation import Observation
from collect.scene import TAG_FACES
from collect.world import World
from transform import Perception, frame_from_observation
from transform._camera import quat_to_matrix

HALF_CUBE = 0.145  # m, the tag centre's distance from the cube centre (0.29 m cube)

# The aspects this survey finds (and docs/perception.md documents) over a full turn about the cube.
DOCUMENTED_ASPECTS = frozenset(
    {
        "ARtag:0 ARtag:4",
        "ARtag:0 ARtag:1 ARtag:4",
        "ARtag:1 ARtag:4",
        "ARtag:1 ARtag:2 ARtag:4",
        "ARtag:2 ARtag:4",
        "ARtag:2 ARtag:3 ARtag:4",
        "ARtag:3 ARtag:4",
        "ARtag:3 ARtag:0 ARtag:4",
    }
)


def tag_truth(obs: Observation) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Tag id -> (true world centre, true outward normal)."""
    rotation = quat_to_matrix(obs.object_quat)
    out = {}
    for tag_id, normal in TAG_FACES.items():
        n = rotation @ np.asarray(normal)
        out[tag_id] = (obs.object_pos + HALF_CUBE * n, n)
    return out


def facing_cosines(obs: Observation) -> dict[int, float]:
    """Tag id -> cosine between its normal and the direction to the camera (> 0: faces it)."""
    out = {}
    for tag_id, (centre, normal) in tag_truth(obs).items():
        to_camera = obs.cam_pos - centre
        out[tag_id] = float(normal @ to_camera / np.linalg.norm(to_camera))
    return out


def cube_yaw(obs: Observation) -> float:
    rotation = quat_to_matrix(obs.object_quat)
    return math.atan2(rotation[1, 0], rotation[0, 0])


def bearing(obs: Observation) -> float:
    """The robot's polar angle about the true cube centre, in the cube frame (0: facing tag 0)."""
    base, centre = obs.base_pose, obs.object_pos
    return wrap(math.atan2(base[1] - centre[1], base[0] - centre[0]) - cube_yaw(obs))


def head_on_theta(obs: Observation, face: int, offset: float = 0.0) -> float:
    """The ORBIT angle that puts the robot in front of side `face` (0-3), plus `offset` rad."""
    return wrap(face * math.pi / 2 + offset - bearing(obs))


@dataclass(frozen=True)
class SurveyPoint:
    bearing_deg: float  # the robot's true bearing about the cube, cube frame (0: facing tag 0)
    aspect: str
    cosines: dict[int, float]  # facing_cosines of the view


def orbit_survey(world: World, steps: int = 72, step_deg: float = 5.0) -> list[SurveyPoint]:
    """The aspect after each of `steps` ORBITs of `step_deg` about the perceived centre,
    starting head-on to tag 0."""
    perception = Perception()
    obs = world.observe()
    perception.observe(frame_from_observation(obs, -1))
    world.orbit(head_on_theta(obs, 0), _centre(perception))
    obs = world.observe()
    perception.observe(frame_from_observation(obs, 0))
    out = []
    for step in range(1, steps + 1):
        world.orbit(math.radians(step_deg), _centre(perception))
        obs = world.observe()
        percept = perception.observe(frame_from_observation(obs, step))
        out.append(SurveyPoint(math.degrees(bearing(obs)), percept.aspect, facing_cosines(obs)))
    return out


def _centre(perception: Perception) -> np.ndarray:
    centre = perception.centre
    if centre is None:  # the survey starts facing the cube, so a tag is always in view
        raise RuntimeError("no object-centre estimate: no tag has been seen")
    return centre


def aspect_widths(survey: Sequence[SurveyPoint]) -> list[tuple[str, float, float, float]]:
    """Runs of one aspect around a survey that closes the circle: (aspect, start deg, end deg,
    width deg), each boundary halfway between the last sample of a run and the next sample."""
    points = [(p.bearing_deg, p.aspect) for p in survey]
    n = len(points)
    first = next(i for i in range(n) if points[i][1] != points[i - 1][1])
    ordered = points[first:] + points[:first]
    runs: list[list[tuple[float, str]]] = []
    for sample in ordered:
        if runs and runs[-1][-1][1] == sample[1]:
            runs[-1].append(sample)
        else:
            runs.append([sample])
    out = []
    for i, run in enumerate(runs):
        before = runs[i - 1][-1][0]
        after = runs[(i + 1) % len(runs)][0][0]
        start = run[0][0] - wrap(math.radians(run[0][0] - before)) * 90 / math.pi
        end = run[-1][0] + wrap(math.radians(after - run[-1][0])) * 90 / math.pi
        width = math.degrees(wrap(math.radians(end - start))) % 360.0
        out.append(
            (
                run[0][1],
                math.degrees(wrap(math.radians(start))),
                math.degrees(wrap(math.radians(end))),
                width,
            )
        )
    return out


def add_command(subparsers) -> None:
    parser = subparsers.add_parser(
        "aspect-survey",
        help="the aspects around the cube over a full turn of ORBITs (docs/perception.md)",
        description=__doc__.split("\n")[0],
    )
    parser.set_defaults(run=_main)


def _main(args) -> int:
    for steps, step_deg in ((72, 5.0), (360, 1.0)):
        with World(WorldConfig(noise=NoiseConfig(enabled=False)), seed=0) as world:
            survey = orbit_survey(world, steps, step_deg)
        travelled = sum(
            wrap(math.radians(b.bearing_deg - a.bearing_deg))
            for a, b in zip(survey, survey[1:], strict=False)
        )
        print(
            f"{steps} x ORBIT({step_deg:g} deg), noise off, seed 0: mean step "
            f"{math.degrees(travelled) / (steps - 1):.3f} deg"
        )
        print("| aspect | from (deg) | to (deg) | width (deg) |")
        print("| --- | ---: | ---: | ---: |")
        for aspect, start, end, width in aspect_widths(survey):
            print(f"| `{aspect}` | {start:.1f} | {end:.1f} | {width:.1f} |")
    return 0
