"""One trial's loop, with no disk I/O: observe, select, act, observe, perceive, learn, emit rows.

`Rollout.begin()` makes the step -1 rows (the initial observation); each `Rollout.step(k)` selects
one action with the learner's policy and runs it through `Rollout.act(k, selection)`, which
returns its rows for every raw table. The collector decides when to write them. The Gymnasium
environment (collect/env.py) calls `act` with the agent's own choice: one code path for the world.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field

import numpy as np

from atglab.images import encode_depth_png, encode_rgb_png
from collect.observation import Observation, Wrench
from collect.recording import TagOutline, view_jpeg
from collect.world import ActionResult, World
from learn import Learner, Selection, experience_row
from transform import Percept, Perception, SensorFrame, TagDetection, frame_from_observation


@dataclass
class StepRows:
    """Rows for the raw tables produced by one step (or by the initial observation)."""

    experiences: list[dict] = field(default_factory=list)
    frames: list[dict] = field(default_factory=list)
    wrenches: list[dict] = field(default_factory=list)
    poses: list[dict] = field(default_factory=list)
    tags: list[TagOutline] = field(default_factory=list)  # for the recording's outlines
    # The recording's camera JPEG of each frames row (collect.recording.view_jpeg), made from the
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


class Rollout:
    def __init__(
        self,
        run_id: str,
        world: World,
        perception: Perception,
        learner: Learner,
        worker: Executor | None,
        views: bool = False,
    ) -> None:
        self.run_id = run_id
        self.world = world
        self.perception = perception
        self.learner = learner
        # Encodes PNGs off the simulation thread; None (an environment nobody logs) skips the
        # encoding and the raw-table rows: a step then yields its experiences row alone.
        self._worker = worker
        self._views = views  # also encode each frame's JPEG for the recording (StepRows.jpegs)
        self.aspect = ""
        # The latest observation and its perception input, for the environment's views.
        self.observation: Observation | None = None
        self.frame: SensorFrame | None = None
        # Until a tag is seen, the object is assumed where a trial puts it: ahead of the robot.
        cube = world.config.cube
        self.centre = np.array([cube.distance, 0.0, cube.size / 2])

    def begin(self) -> StepRows:
        """Observe the starting view (step -1)."""
        return self._observe(-1, StepRows())

    def step(self, step: int) -> StepRows:
        """Select one action with the learner's policy, execute it, observe and learn from it."""
        return self.act(step, self.learner.select(self.aspect, self.world.grasping))

    def act(self, step: int, selection: Selection) -> StepRows:
        """Execute `selection` (already checked to be available), then observe and learn."""
        before, centre = self.aspect, self.centre.copy()
        result = self._execute(selection.action, selection.rho)
        rows = StepRows()
        for sample in result.samples if self._worker is not None else ():
            for w in sample.wrenches:
                rows.wrenches.append(_wrench_row(self.run_id, step, sample.sim_time, w, False))
        self._observe(step, rows)
        update = self.learner.update(before, selection.action, selection.rho, self.aspect, step)
        rows.experiences.append(
            experience_row(
                self.run_id,
                step,
                selection,
                before,
                self.aspect,
                update,
                (result.sim_time_start, result.sim_time_end),
                result.converged,  # the controller's, as in every log (learn/_experience.py)
                centre.tolist(),
            )
        )
        return rows

    def absorb(self, percept: Percept) -> None:
        """Take the current aspect and centre estimate from a percept (online or on resume)."""
        self.aspect = percept.aspect
        if percept.centre is not None:
            self.centre = np.asarray(percept.centre, float)

    def _execute(self, action: str, rho: np.ndarray) -> ActionResult:
        if action == "ORBIT":
            return self.world.orbit(float(np.asarray(rho).reshape(-1)[0]), self.centre)
        if action == "GRASP":
            return self.world.grasp(np.asarray(rho, float), self.centre)
        return self.world.release(self.centre)

    def _look(self) -> tuple[Observation, tuple[TagDetection, ...] | None]:
        """Observe, detecting the tags while the world makes the depth image on its worker
        thread: the same detections `Perception.observe` would make (None: it makes them)."""
        found: list[tuple[TagDetection, ...]] = []
        obs = self.world.observe(on_rgb=lambda rgb: found.append(self.perception.detect(rgb)))
        return obs, found[0] if found else None

    def _observe(self, step: int, rows: StepRows) -> StepRows:
        obs, detections = self._look()
        # What perception sees: the noisy image the frames row gives back (atglab.frames).
        frame = frame_from_observation(obs, step)
        self.observation, self.frame = obs, frame
        percept = self.perception.observe(frame, detections)
        self.absorb(percept)
        worker = self._worker
        if worker is None:
            return rows  # nobody writes (an environment nobody logs): no raw-table rows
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
        return rows
