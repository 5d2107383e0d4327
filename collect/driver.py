"""The world driver: actions in, percepts out, with no file I/O.

`WorldDriver.act(action, rho)` runs ORBIT, GRASP, RELEASE, LIFT or PLACE aimed at perception's
object-centre estimate (the controllers never read the true pose), observes, and passes the noisy
frame through online perception; with a `worker` it also encodes the step's rows for the raw
tables. The rollout, the Gymnasium environment, identification and the ground truth all drive the
world through it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field

import numpy as np

from atglab.images import encode_depth_png, encode_rgb_png
from collect.actions import ActionResult
from collect.camera_views import TagOutline, view_jpeg
from collect.observation import Observation, Wrench
from collect.settings import perception_config
from collect.world import World
from transform import Percept, Perception, SensorFrame, TagDetection, frame_from_observation


@dataclass
class StepRows:
    """Rows for the raw tables produced by one step (or by the initial observation)."""

    experiences: list[dict] = field(default_factory=list)
    frames: list[dict] = field(default_factory=list)
    wrenches: list[dict] = field(default_factory=list)
    poses: list[dict] = field(default_factory=list)
    tags: list[TagOutline] = field(default_factory=list)  # for the recording's outlines
    # The recording's camera JPEG of each frames row (collect.camera_views.view_jpeg), made from the
    # array while it is at hand; empty when nobody encodes (an environment nobody logs).
    jpegs: list[bytes | Future] = field(default_factory=list)

    def extend(self, other: StepRows) -> None:
        for name in ("experiences", "frames", "wrenches", "poses", "tags", "jpegs"):
            getattr(self, name).extend(getattr(other, name))

    def resolve(self) -> StepRows:
        """Wait for the frames' PNG encodings (and the JPEGs) and put the bytes in place."""
        for row in self.frames:
            for key in ("rgb_png", "depth_png"):
                if isinstance(row[key], Future):
                    row[key] = row[key].result()
        self.jpegs = [j.result() if isinstance(j, Future) else j for j in self.jpegs]
        return self


def _wrench_row(run_id: str, step: int, sim_time: float, w: Wrench, observed: bool) -> dict:
    # tolist() gives the floats float(w.force[i]) would, without indexing numpy nine times
    # (a GRASP logs dozens of samples of both hands: ~30 rows an action on average).
    fx, fy, fz = w.force.tolist()
    tx, ty, tz = w.torque.tolist()
    px, py, pz = w.position.tolist()
    return {
        "run_id": run_id,
        "step": step,
        "sim_time": sim_time,
        "hand": w.hand,
        "fx": fx,
        "fy": fy,
        "fz": fz,
        "tx": tx,
        "ty": ty,
        "tz": tz,
        "px": px,
        "py": py,
        "pz": pz,
        "observed": observed,
    }


def _now(encode: Callable[[np.ndarray], bytes], image: np.ndarray) -> bytes:
    return encode(image)


def frame_row(
    run_id: str,
    step: int,
    obs: Observation,
    run: Callable[..., bytes | Future | None] = _now,
) -> dict:
    """The `frames` row of an observation: the clean render (PNG) and its noise key.

    `run(encode, image)` does the encoding: inline by default, or an executor's `submit`.
    """
    k = obs.intrinsics
    return {
        "run_id": run_id,
        "step": step,
        "sim_time": obs.sim_time,
        "rgb_png": run(encode_rgb_png, obs.rgb_clean),
        "depth_png": run(encode_depth_png, obs.depth_clean_mm),
        "width": k.width,
        "height": k.height,
        "fx": k.fx,
        "fy": k.fy,
        "cx": k.cx,
        "cy": k.cy,
        "cam_pos": obs.cam_pos.tolist(),
        "cam_quat": obs.cam_quat.tolist(),
        "noise_seed": obs.noise.seed,
        "noise_index": obs.noise.index,
        "pixel_noise": obs.noise.pixel_noise,
        "depth_noise_a": obs.noise.depth_noise_a,
        "depth_noise_b": obs.noise.depth_noise_b,
    }


@dataclass(frozen=True)
class Percepts:
    """What one observation gave: the world's, perception's, and the rows to log."""

    step: int
    observation: Observation
    frame: SensorFrame  # perception's input: the noisy image the frames row gives back
    percept: Percept  # the aspect, the features, the centre estimate, the tags
    rows: StepRows  # empty unless the driver encodes (a worker given)
    result: ActionResult | None  # the action's; None for a look

    @property
    def aspect(self) -> str:
        return self.percept.aspect


class WorldDriver:
    """A world and its online perception: actions in, percepts out (module docstring)."""

    def __init__(
        self,
        world: World,
        *,
        run_id: str = "",
        worker: Executor | None = None,
        views: bool = False,
    ) -> None:
        self.world = world
        self.run_id = run_id  # the rows' run_id
        # Encodes PNGs off the simulation thread; None (nobody logs) skips the encoding and the
        # raw-table rows.
        self._worker = worker
        self._views = views  # also encode each frame's JPEG for the recording (StepRows.jpegs)
        # Until a tag is seen, the object is assumed where a trial puts it: ahead of the robot.
        cube = world.config.cube
        self.restart(np.array([cube.distance, 0.0, cube.size / 2]))

    def restart(self, centre: np.ndarray) -> None:
        """Fresh perception, as at a trial's start (the next observation is step -1), with the
        world where it is; `centre` is the estimate actions aim at until a tag is seen."""
        self.perception = Perception(perception_config(self.world.config))
        self.next_step = -1
        self.aspect = ""
        self.centre = centre
        # The latest observation and its perception input (None before the first look).
        self.observation: Observation | None = None
        self.frame: SensorFrame | None = None

    def look(self) -> Percepts:
        """Observe and perceive without acting."""
        return self._observe(StepRows(), None)

    def act(self, action: str, rho: Sequence[float] | np.ndarray) -> Percepts:
        """Execute `action` with its parameters (theta for ORBIT, the grasp offset for GRASP,
        psi for PLACE, none for RELEASE and LIFT), then observe and perceive."""
        result = self.execute(action, rho)
        rows = StepRows()
        if self._worker is not None:
            for sample in result.samples:
                for w in sample.wrenches:
                    rows.wrenches.append(
                        _wrench_row(self.run_id, self.next_step, sample.sim_time, w, False)
                    )
        return self._observe(rows, result)

    def execute(self, action: str, rho: Sequence[float] | np.ndarray) -> ActionResult:
        """Execute `action` aimed at the centre estimate, without observing."""
        return execute(self.world, action, rho, self.centre)

    def perceive(
        self, frame: SensorFrame, detections: tuple[TagDetection, ...] | None = None
    ) -> Percept:
        """Pass `frame` through perception and take its aspect and centre estimate: a frame just
        observed, or a stored one (a resumed run replays its log through here)."""
        percept = self.perception.observe(frame, detections)
        self.aspect = percept.aspect
        if percept.centre is not None:
            self.centre = np.asarray(percept.centre, float)
        self.next_step = percept.step + 1
        return percept

    def close(self) -> None:
        self.world.close()

    def _look(self) -> tuple[Observation, tuple[TagDetection, ...] | None]:
        """Observe, detecting the tags while the world makes the depth image on its worker
        thread: the same detections `Perception.observe` would make (None: it makes them)."""
        found: list[tuple[TagDetection, ...]] = []
        obs = self.world.observe(on_rgb=lambda rgb: found.append(self.perception.detect(rgb)))
        return obs, found[0] if found else None

    def _observe(self, rows: StepRows, result: ActionResult | None) -> Percepts:
        step = self.next_step
        obs, detections = self._look()
        frame = frame_from_observation(obs, step)
        self.observation, self.frame = obs, frame
        percept = self.perceive(frame, detections)
        worker = self._worker
        if worker is not None:
            self._rows(rows, worker, step, obs, percept)
        return Percepts(step, obs, frame, percept, rows, result)

    def _rows(
        self, rows: StepRows, worker: Executor, step: int, obs: Observation, percept: Percept
    ) -> None:
        # Encoded on a worker thread (OpenCV releases the GIL) while the next action runs;
        # StepRows.resolve() swaps the futures for the bytes before anything is written.
        rows.frames.append(frame_row(self.run_id, step, obs, worker.submit))
        if self._views:
            rows.jpegs.append(worker.submit(view_jpeg, obs.rgb_clean))
        for w in obs.wrenches:
            rows.wrenches.append(_wrench_row(self.run_id, step, obs.sim_time, w, True))
        rows.poses.append(
            {
                "run_id": self.run_id,
                "step": step,
                "sim_time": obs.sim_time,
                "base_x": float(obs.base_pose[0]),
                "base_y": float(obs.base_pose[1]),
                "base_yaw": float(obs.base_pose[2]),
                "object_pos": obs.object_pos.tolist(),
                "object_quat": obs.object_quat.tolist(),
                "hand_left_pos": obs.hand_pos[0].tolist(),
                "hand_right_pos": obs.hand_pos[1].tolist(),
            }
        )
        rows.tags.extend(
            TagOutline(step, tag.tag_id, tuple(map(tuple, np.asarray(tag.corners, float))))
            for tag in percept.tags
        )


def execute(
    world: World, action: str, rho: Sequence[float] | np.ndarray, centre: np.ndarray
) -> ActionResult:
    """Execute one action of any type on `world`, aimed at `centre`, without observing."""
    if action == "ORBIT":
        return world.orbit(float(np.asarray(rho).reshape(-1)[0]), centre)
    if action == "GRASP":
        return world.grasp(np.asarray(rho, float), centre)
    if action == "LIFT":
        return world.lift(centre)
    if action == "PLACE":
        return world.place(float(np.asarray(rho).reshape(-1)[0]), centre)
    return world.release(centre)
