"""Helpers for the transform tests: simulator truth, and short real runs written as raw tables.

`record_run` writes `frames` and `wrenches` exactly as the collector will (atglab.images PNGs,
atglab.parts parts, the schemas' step convention) while perceiving online, so a test can compare
the online percepts with `python -m transform` on the stored tables.

Run `python tests/_transform_fixtures.py` to print the orbit-aspect table in docs/perception.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from atglab.parts import file_metadata, write_part
from collect.observation import Observation
from collect.rollout import frame_row
from collect.scene import TAG_FACES
from collect.world import World
from transform import Percept, Perception, frame_from_observation
from transform._camera import quat_to_matrix

HALF_CUBE = 0.145  # m, the tag centre's distance from the cube centre (0.29 m cube)

Action = tuple[str, tuple[float, ...]]
ScriptItem = Action | Callable[[Observation], Action]


# ------------------------------------------------------------------------------------ truth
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


def wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def bearing(obs: Observation) -> float:
    """The robot's polar angle about the true cube centre, in the cube frame (0: facing tag 0)."""
    base, centre = obs.base_pose, obs.object_pos
    return wrap(math.atan2(base[1] - centre[1], base[0] - centre[0]) - cube_yaw(obs))


def head_on_theta(obs: Observation, face: int, offset: float = 0.0) -> float:
    """The ORBIT angle that puts the robot in front of side `face` (0-3), plus `offset` rad."""
    return wrap(face * math.pi / 2 + offset - bearing(obs))


# ------------------------------------------------------------------------------- recording
@dataclass(frozen=True)
class RecordedRun:
    run_dir: Path
    run_id: str
    percepts: tuple[Percept, ...]  # online perception, step -1 first
    observations: tuple[Observation, ...]


def record_run(
    run_dir: Path,
    world: World,
    script: Sequence[ScriptItem],
    run_id: str = "test-run",
    parts: int = 2,
) -> RecordedRun:
    """Observe (step -1), run the script (steps 0..), write frames + wrenches, perceive online.

    Actions use the online perception's centre estimate, as the collector's will. A script item
    may be a function of the latest observation (tests use truth to set up a head-on grasp).
    """
    perception = Perception()
    frames: list[dict] = []
    wrenches: list[dict] = []
    observations, percepts = [], []

    def sense(step: int, samples: Sequence = ()) -> Observation:
        obs = world.observe()
        frames.append(frame_row(run_id, step, obs))
        for sample in samples:
            wrenches.extend(_wrench_rows(run_id, step, sample.sim_time, sample.wrenches, False))
        wrenches.extend(_wrench_rows(run_id, step, obs.sim_time, obs.wrenches, True))
        percepts.append(perception.observe(frame_from_observation(obs, step)))
        observations.append(obs)
        return obs

    obs = sense(-1)
    for step, item in enumerate(script):
        action, params = item(obs) if callable(item) else item
        centre = perception.centre
        if action == "ORBIT":
            result = world.orbit(params[0], centre)
        elif action == "GRASP":
            result = world.grasp(np.asarray(params), centre)
        elif action == "RELEASE":
            result = world.release(centre)
        else:
            raise ValueError(f"unknown action {action!r}")
        obs = sense(step, result.samples)
    _write(run_dir, "frames", frames, parts)
    _write(run_dir, "wrenches", wrenches, parts)
    return RecordedRun(Path(run_dir), run_id, tuple(percepts), tuple(observations))


def _wrench_rows(
    run_id: str, step: int, sim_time: float, pair: Sequence, observed: bool
) -> list[dict]:
    rows = []
    for wrench in pair:
        f, t, p = wrench.force, wrench.torque, wrench.position
        rows.append(
            {
                "run_id": run_id,
                "step": step,
                "sim_time": sim_time,
                "hand": wrench.hand,
                "fx": f[0],
                "fy": f[1],
                "fz": f[2],
                "tx": t[0],
                "ty": t[1],
                "tz": t[2],
                "px": p[0],
                "py": p[1],
                "pz": p[2],
                "observed": observed,
            }
        )
    return rows


def _write(run_dir: Path, table: str, rows: list[dict], parts: int) -> None:
    """Rows as `parts` parts (several, to exercise multi-part reading), split by step."""
    steps = sorted({r["step"] for r in rows})
    chunks = np.array_split(np.array(steps), parts)
    for index, chunk in enumerate(c for c in chunks if len(c)):
        keep = set(chunk.tolist())
        part = [r for r in rows if r["step"] in keep]
        write_part(
            run_dir, table, index, {k: [r[k] for r in part] for k in part[0]}, file_metadata("test")
        )


# --------------------------------------------------------------------- orbit aspect survey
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
    world.orbit(head_on_theta(obs, 0), perception.centre)
    obs = world.observe()
    perception.observe(frame_from_observation(obs, 0))
    out = []
    for step in range(1, steps + 1):
        world.orbit(math.radians(step_deg), perception.centre)
        obs = world.observe()
        percept = perception.observe(frame_from_observation(obs, step))
        out.append(SurveyPoint(math.degrees(bearing(obs)), percept.aspect, facing_cosines(obs)))
    return out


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


if __name__ == "__main__":
    from collect.config import NoiseConfig, WorldConfig

    for steps, step_deg in ((72, 5.0), (360, 1.0)):
        world = World(WorldConfig(noise=NoiseConfig(enabled=False)), seed=0)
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
