"""The simulated world: MuJoCo physics and rendering behind ORBIT, GRASP and RELEASE.

The controllers act on the object-centre estimate the caller passes in (perception supplies it);
they never read the simulator's object pose. Only `observe()` reports the true object pose, for
logging and evaluation.
"""

from __future__ import annotations

import math
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from typing import cast

import mujoco
import numpy as np

from atglab.angles import wrap_scalar
from atglab.objects import get_object
from atglab.seeding import Stream, make_rng
from atglab.sensor_noise import ImageNoise, apply_image_noise, draw_image_noise
from collect.config import WorldConfig
from collect.controllers import (
    clip_norm,
    control_basis_step,
    gaze_pitch,
    orbit_potential,
    pose_potential,
)
from collect.observation import CameraIntrinsics, Observation, Wrench
from collect.rgbd import render_rgbd_mm
from collect.scene import ARM_HOME, ARM_JOINTS, HAND_RADIUS, HANDS, HEAD_OFFSET_X, build_model
from transform.tactile import TactilePercept, tactile_percept

_STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
_SKYBOX = int(mujoco.mjtRndFlag.mjRND_SKYBOX)


class ActionError(ValueError):
    """An action was refused: bad parameters or not available in the current state."""


@dataclass(frozen=True)
class WrenchSample:
    sim_time: float
    wrenches: tuple[Wrench, Wrench]


@dataclass(frozen=True)
class ActionResult:
    action: str
    rho: tuple[float, ...]
    converged: bool
    sim_time_start: float
    sim_time_end: float
    samples: tuple[WrenchSample, ...] = ()
    tactile: TactilePercept | None = None


@dataclass
class _Internal:
    """World bookkeeping beyond the MuJoCo state, saved and restored with it."""

    grasping: bool = False
    pregrasp_base: np.ndarray = field(default_factory=lambda: np.zeros(3))
    tare: np.ndarray = field(default_factory=lambda: np.zeros((2, 6)))
    frames: int = 0  # head-camera frames observed since reset: the next frame's noise index


class World:
    """One trial's world. Deterministic given the seed and the action sequence."""

    def __init__(self, config: WorldConfig | None = None, seed: int = 0) -> None:
        self.config = config or WorldConfig()
        # The physical object; the controllers only ever use the robot's prior (config.cube).
        self.object = get_object(self.config.object, self.config.catalogue or None)
        self.model = build_model(self.config, self.object)
        self.data = mujoco.MjData(self.model)
        self._renderer: mujoco.Renderer | None = None
        # The next frame's sensor-noise draws, made on a worker thread (atglab.sensor_noise).
        self._noise_pool: ThreadPoolExecutor | None = None
        self._next_draws: tuple[ImageNoise, Future] | None = None
        m = self.model
        self._base_qpos = np.array(
            [m.jnt_qposadr[m.joint(n).id] for n in ("base_x", "base_y", "base_yaw")]
        )
        self._base_act = np.array([m.actuator(n).id for n in ("base_x", "base_y", "base_yaw")])
        self._head_act = m.actuator("head_pitch").id
        self._head_qpos = m.jnt_qposadr[m.joint("head_pitch").id]
        self._arm_dof = {
            h: np.array([m.jnt_dofadr[m.joint(f"{h}_{j}").id] for j in ARM_JOINTS]) for h in HANDS
        }
        self._arm_qpos = {
            h: np.array([m.jnt_qposadr[m.joint(f"{h}_{j}").id] for j in ARM_JOINTS]) for h in HANDS
        }
        self._arm_act = {
            h: np.array([m.actuator(f"{h}_{j}").id for j in ARM_JOINTS]) for h in HANDS
        }
        self._site = {h: m.site(f"{h}_wrist").id for h in HANDS}
        self._sensor = {
            h: (m.sensor_adr[m.sensor(f"{h}_force").id], m.sensor_adr[m.sensor(f"{h}_torque").id])
            for h in HANDS
        }
        self._cube_qpos = m.jnt_qposadr[m.joint("cube").id]
        self._camera = m.camera("head").id
        self._jac = np.zeros((3, m.nv))
        self._internal = _Internal()
        self._pending_wrenches: tuple[Wrench, Wrench] | None = None
        self.reset(seed)

    # ----------------------------------------------------------------- trial set-up and state
    def reset(self, seed: int) -> None:
        """Start a trial: the robot at home, the cube at a seeded position and yaw in front."""
        self.seed = seed
        self._placement_rng = make_rng(seed, Stream.PLACEMENT)
        self._execution_rng = make_rng(seed, Stream.EXECUTION)
        self._sensor_rng = make_rng(seed, Stream.SENSOR)
        mujoco.mj_resetDataKeyframe(self.model, self.data, 0)
        cube = self.config.cube
        jitter = self._placement_rng.uniform(-cube.position_jitter, cube.position_jitter, size=2)
        yaw = self._placement_rng.uniform(-math.pi, math.pi)
        adr = self._cube_qpos
        self.data.qpos[adr : adr + 3] = (cube.distance + jitter[0], jitter[1], self.object.half[2])
        self.data.qpos[adr + 3 : adr + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        self.data.ctrl[:] = 0.0
        self.data.ctrl[self._head_act] = self.data.qpos[self._head_qpos]
        for hand in HANDS:
            self.data.ctrl[self._arm_act[hand]] = self.data.qpos[self._arm_qpos[hand]]
        mujoco.mj_forward(self.model, self.data)
        self._internal = _Internal(pregrasp_base=self.base_pose())
        self._pending_wrenches = None
        self._settle(self.config.control.settle_time)
        self._tare()
        if self._renderer is not None:
            # As after set_state: the renderer's last bits depend on the frame it drew before, and
            # drawing this scene once makes the first observation equal a fresh World's.
            self._render_rgbd()

    def get_state(self) -> dict:
        """Everything that determines the future: MuJoCo state, RNG states, bookkeeping."""
        state = np.empty(mujoco.mj_stateSize(self.model, _STATE_SPEC))
        mujoco.mj_getState(self.model, self.data, state, _STATE_SPEC)
        return {
            "seed": self.seed,
            "mj_state": state,
            "rng": [g.bit_generator.state for g in self._rngs()],
            "grasping": self._internal.grasping,
            "pregrasp_base": self._internal.pregrasp_base.copy(),
            "tare": self._internal.tare.copy(),
            "frames": self._internal.frames,
            "pending_wrenches": None
            if self._pending_wrenches is None
            else [
                [w.force.tolist(), w.torque.tolist(), w.position.tolist()]
                for w in self._pending_wrenches
            ],
        }

    def set_state(self, state: dict) -> None:
        self.seed = state["seed"]
        mujoco.mj_setState(self.model, self.data, np.asarray(state["mj_state"]), _STATE_SPEC)
        mujoco.mj_forward(self.model, self.data)
        for gen, rng_state in zip(self._rngs(), state["rng"], strict=True):
            gen.bit_generator.state = rng_state
        self._internal = _Internal(
            grasping=bool(state["grasping"]),
            pregrasp_base=np.array(state["pregrasp_base"], float),
            tare=np.array(state["tare"], float),
            frames=int(state["frames"]),
        )
        # The software renderer's output depends (in the last bits) on the frame it drew before;
        # drawing the restored scene once, without noise, makes the next frame match an
        # uninterrupted run's bit for bit.
        self._render_rgbd()
        pending = state.get("pending_wrenches")
        self._pending_wrenches = (
            None
            if pending is None
            else cast(
                tuple[Wrench, Wrench],  # one per hand: zip(..., strict=True) checked the length
                tuple(
                    Wrench(hand, np.array(f), np.array(t), np.array(p))
                    for hand, (f, t, p) in zip(HANDS, pending, strict=True)
                ),
            )
        )

    def _rngs(self) -> tuple[np.random.Generator, ...]:
        return (self._placement_rng, self._execution_rng, self._sensor_rng)

    @property
    def grasping(self) -> bool:
        return self._internal.grasping

    @property
    def sim_time(self) -> float:
        return float(self.data.time)

    def available_actions(self) -> tuple[str, ...]:
        return ("RELEASE",) if self.grasping else ("ORBIT", "GRASP")

    def base_pose(self) -> np.ndarray:
        return self.data.qpos[self._base_qpos].copy()

    def object_position(self) -> np.ndarray:
        """The simulator's true object position: for evaluation only, never for control."""
        adr = self._cube_qpos
        return self.data.qpos[adr : adr + 3].copy()

    def hand_position(self, hand: str) -> np.ndarray:
        return self.data.site_xpos[self._site[hand]].copy()

    # ----------------------------------------------------------------------------- actions
    def orbit(self, theta: float, centre: np.ndarray) -> ActionResult:
        """ORBIT(theta): move on the circle of radius R about `centre` by theta, face `centre`."""
        self._require("ORBIT")
        theta = _check_angle(theta)
        centre = _check_vector(centre, "centre", 3)
        ctl, noise = self.config.control, self.config.noise
        start = self.sim_time
        radius, slip, heading_err = ctl.orbit_radius, 0.0, 0.0
        if noise.enabled:  # the robot believes it went by theta; the world disagrees a little
            slip_std = max(noise.orbit_slip_min, noise.orbit_slip_per_rad * abs(theta))
            slip = float(self._execution_rng.normal(0.0, slip_std))
            radius += float(self._execution_rng.normal(0.0, noise.radius_error))
            heading_err = float(self._execution_rng.normal(0.0, noise.heading_error))
        base = self.base_pose()
        angle = math.atan2(base[1] - centre[1], base[0] - centre[0])
        goal = angle + theta + slip
        tracker = {"angle": angle}

        def step() -> bool:
            base = self.base_pose()
            raw = math.atan2(base[1] - centre[1], base[0] - centre[0])
            tracker["angle"] += wrap_scalar(raw - tracker["angle"])  # unwrap continuously
            dphi, jac = orbit_potential(base, centre, radius, goal, tracker["angle"])
            dphi[2] += heading_err
            du = control_basis_step(jac, dphi, ctl.orbit_gain)
            self._command_base(du)
            self._aim_head(centre)
            speed = math.hypot(*self.data.qvel[self._base_qpos[:2]].tolist())
            return (
                abs(dphi[0]) < ctl.orbit_tol_pos
                and abs(dphi[1]) * radius < ctl.orbit_tol_pos
                and abs(dphi[2]) < ctl.orbit_tol_angle
                and speed < 0.05
            )

        converged = self._run(step, ctl.orbit_timeout)
        self._stop_base()
        self._settle(ctl.settle_time, centre)
        return ActionResult("ORBIT", (theta,), converged, start, self.sim_time)

    def grasp(self, rho: np.ndarray, centre: np.ndarray) -> ActionResult:
        """GRASP(rho): approach, place the hands at rho +/- half the width, squeeze, judge."""
        self._require("GRASP")
        rho = _check_vector(rho, "rho", 3)
        low, high = np.array(self.config.grasp_low), np.array(self.config.grasp_high)
        if np.any(rho < low - 1e-9) or np.any(rho > high + 1e-9):
            raise ActionError(
                f"rho {rho.tolist()} is outside the GRASP box {low.tolist()}..{high.tolist()}"
            )
        centre = _check_vector(centre, "centre", 3)
        ctl = self.config.control
        start = self.sim_time
        samples: list[WrenchSample] = []
        pregrasp = self.base_pose()
        self._internal.pregrasp_base = pregrasp.copy()
        yaw = pregrasp[2]
        forward = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        lateral = np.array([-math.sin(yaw), math.cos(yaw), 0.0])  # towards the robot's left
        grasp_centre = centre + rho[0] * forward + rho[1] * lateral + np.array([0, 0, rho[2]])
        approach = np.array([*(grasp_centre[:2] - ctl.reach_distance * forward[:2]), yaw])
        half = self.config.cube.size / 2
        open_offset = half + HAND_RADIUS + ctl.hand_clearance

        ok = self._move_base(approach, centre)
        # Over the top, then down beside the faces: a straight reach from the tucked pose could
        # sweep a hand through the cube and push (or tip) it before the grasp has begun.
        targets = self._hand_targets(grasp_centre, lateral, open_offset)
        ok = ok and self._reach(self._above(targets, centre), centre)
        ok = ok and self._reach(targets, centre)
        self._tare()
        ok = ok and self._squeeze(grasp_centre, lateral, open_offset, centre, samples)
        if ok:
            self._settle(ctl.settle_time, centre)
        # The grasp is judged on the very reading the next observation reports, so the world's
        # verdict and perception's tactile feature (same function, same numbers) always agree.
        reading = self._wrenches(noisy=True)
        percept = tactile_percept(
            reading[0].force,
            reading[1].force,
            reading[0].position,
            reading[1].position,
            self.config.grasp_thresholds,
        )
        valid = ok and percept.valid
        if valid:
            self._internal.grasping = True
            self._pending_wrenches = reading
        else:  # a failed grasp retreats to the pre-grasp pose at once
            self._retreat(grasp_centre, lateral, open_offset, centre)
        return ActionResult(
            "GRASP", tuple(rho.tolist()), valid, start, self.sim_time, tuple(samples), percept
        )

    def release(self, centre: np.ndarray | None = None) -> ActionResult:
        """RELEASE: open the hands and retreat to the pre-grasp base pose."""
        self._require("RELEASE")
        start = self.sim_time
        pos = (self.hand_position("left") + self.hand_position("right")) / 2
        yaw = self.base_pose()[2]
        lateral = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        half = self.config.cube.size / 2
        look = pos if centre is None else _check_vector(centre, "centre", 3)
        self._internal.grasping = False
        ok = self._retreat(
            pos, lateral, half + HAND_RADIUS + self.config.control.hand_clearance, look
        )
        return ActionResult("RELEASE", (), ok, start, self.sim_time)

    # --------------------------------------------------------------------------- sensing
    def observe(self) -> Observation:
        """Render the head camera (RGB-D) and read both wrists, with sensor noise if enabled."""
        cam_cfg, noise = self.config.camera, self.config.noise
        # After mj_step the derived quantities (poses, sensors) lag the state by one step;
        # recompute them so an observation, and the next action's first control tick, are a
        # function of the state alone -- as after set_state() on --resume.
        mujoco.mj_forward(self.model, self.data)
        rgb_clean, depth_clean_mm = self._render_rgbd()
        # The noise is a pure function of (seed, frame index, camera) and the clean render, so
        # the collector stores only the clean render and offline perception redraws the noise.
        on = noise.enabled
        image_noise = ImageNoise(
            seed=self.seed,
            index=self._internal.frames,
            pixel_noise=noise.pixel_noise if on else 0.0,
            depth_noise_a=noise.depth_noise_a if on else 0.0,
            depth_noise_b=noise.depth_noise_b if on else 0.0,
        )
        self._internal.frames += 1
        rgb, depth_mm = apply_image_noise(
            rgb_clean, depth_clean_mm, image_noise, self._prefetched(image_noise)
        )
        if on:  # the next frame's draws, made while the next action simulates
            self._prefetch(replace(image_noise, index=image_noise.index + 1), depth_mm.shape)
        fy = (cam_cfg.height / 2) / math.tan(math.radians(cam_cfg.fovy_deg) / 2)
        intrinsics = CameraIntrinsics(
            cam_cfg.width, cam_cfg.height, fy, fy, (cam_cfg.width - 1) / 2, (cam_cfg.height - 1) / 2
        )
        cam_quat = np.empty(4)
        mujoco.mju_mat2Quat(cam_quat, self.data.cam_xmat[self._camera])
        adr = self._cube_qpos
        wrenches = self._pending_wrenches or self._wrenches(noisy=True)
        self._pending_wrenches = None
        return Observation(
            sim_time=self.sim_time,
            rgb=rgb,
            # Whole millimetres in float32: depth_to_mm(depth) gives depth_mm back exactly.
            depth=depth_mm.astype(np.float32) * np.float32(0.001),
            intrinsics=intrinsics,
            cam_pos=self.data.cam_xpos[self._camera].copy(),
            cam_quat=cam_quat,
            wrenches=wrenches,
            base_pose=self.base_pose(),
            hand_pos=(self.hand_position("left"), self.hand_position("right")),
            object_pos=self.data.qpos[adr : adr + 3].copy(),
            object_quat=self.data.qpos[adr + 3 : adr + 7].copy(),
            grasping=self.grasping,
            depth_mm=depth_mm,
            rgb_clean=rgb_clean,
            depth_clean_mm=depth_clean_mm,
            noise=image_noise,
        )

    def _render_rgbd(self) -> tuple[np.ndarray, np.ndarray]:
        renderer = self._get_renderer()
        renderer.update_scene(self.data, self._camera)
        # The head camera never sees the sky (at the orbit radius the horizon is ~13 degrees above
        # the image's top edge, closer in it is higher still), yet the software renderer spent a
        # third of each frame drawing the skybox behind the floor. Off for this camera only.
        flags = renderer.scene.flags
        sky = flags[_SKYBOX]
        flags[_SKYBOX] = 0
        try:
            return render_rgbd_mm(renderer)  # one pass for both (collect/rgbd.py)
        finally:
            flags[_SKYBOX] = sky

    def render(
        self, camera: str = "head", width: int | None = None, height: int | None = None
    ) -> np.ndarray:
        """An RGB image from a named camera (no sensor noise), e.g. "overview"."""
        if width is None and height is None:
            renderer = self._get_renderer()
            renderer.update_scene(self.data, camera)
            return renderer.render()
        # A one-off size gets its own renderer, closed here: a Renderer holds a GL context.
        with mujoco.Renderer(
            self.model, height or self.config.camera.height, width or self.config.camera.width
        ) as renderer:
            renderer.update_scene(self.data, camera)
            return renderer.render()

    def _prefetch(self, noise: ImageNoise, shape: tuple[int, int]) -> None:
        if self._noise_pool is None:
            self._noise_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="world-noise")
        self._next_draws = (noise, self._noise_pool.submit(draw_image_noise, noise, shape))

    def _prefetched(self, noise: ImageNoise) -> tuple[np.ndarray, np.ndarray] | None:
        """The draws made ahead for exactly this key (a reset or set_state changes the key)."""
        ahead, self._next_draws = self._next_draws, None
        return ahead[1].result() if ahead is not None and ahead[0] == noise else None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._noise_pool is not None:
            self._noise_pool.shutdown(wait=True)
            self._noise_pool = None
        self._next_draws = None

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _get_renderer(self) -> mujoco.Renderer:
        if self._renderer is None:
            cam = self.config.camera
            self._renderer = mujoco.Renderer(self.model, cam.height, cam.width)
        return self._renderer

    def _raw_wrench(self, hand: str) -> np.ndarray:
        """World-frame (force on the hand from the world, torque), untared.

        MuJoCo's force/torque sensors report what the parent body exerts on the hand, in the
        site frame; for a hand at rest that is minus the contact force (plus its weight).
        """
        f_adr, t_adr = self._sensor[hand]
        rot = self.data.site_xmat[self._site[hand]].reshape(3, 3)
        force = -(rot @ self.data.sensordata[f_adr : f_adr + 3])
        torque = -(rot @ self.data.sensordata[t_adr : t_adr + 3])
        return np.concatenate([force, torque])

    def _wrenches(self, noisy: bool) -> tuple[Wrench, Wrench]:
        out = []
        noise = self.config.noise
        for i, hand in enumerate(HANDS):
            w = self._raw_wrench(hand) - self._internal.tare[i]
            if noisy and noise.enabled:
                w = w + np.concatenate(
                    [
                        self._sensor_rng.normal(0.0, noise.force_noise, 3),
                        self._sensor_rng.normal(0.0, noise.torque_noise, 3),
                    ]
                )
            out.append(Wrench(hand, w[:3], w[3:], self.hand_position(hand)))
        return out[0], out[1]

    def _tare(self) -> None:
        self._internal.tare = np.stack([self._raw_wrench(h) for h in HANDS])

    # ------------------------------------------------------------------- control plumbing
    def _require(self, action: str) -> None:
        if action not in self.available_actions():
            state = "grasping" if self.grasping else "not grasping"
            raise ActionError(
                f"{action} is not available while {state}; available: "
                f"{', '.join(self.available_actions())}"
            )

    def _run(self, step, timeout: float, period: int | None = None) -> bool:
        """Call `step` (which sets controls) and advance the physics until it reports done.

        `step` runs every `period` physics steps (the control period, default from the config):
        the servos and velocity actuators hold its command in between, and the Python control
        code, not mj_step, was most of an action's simulation time.
        """
        period = self.config.control.control_period if period is None else period
        end = self.data.time + timeout
        while self.data.time < end:
            if step():
                return True
            mujoco.mj_step(self.model, self.data, period)
        return False

    def _settle(self, duration: float, look: np.ndarray | None = None) -> None:
        self._stop_base()
        end = self.data.time + duration
        period = self.config.control.control_period
        while self.data.time < end:
            if look is not None:
                self._aim_head(look)
            mujoco.mj_step(self.model, self.data, period)

    def _command_base(self, du: np.ndarray) -> None:
        ctl = self.config.control
        vx, vy, turn = du.tolist()  # plain floats: this runs at every physics step
        speed = math.hypot(vx, vy)
        if speed > ctl.base_max_speed:
            vx, vy = vx * (ctl.base_max_speed / speed), vy * (ctl.base_max_speed / speed)
        turn = min(max(turn, -ctl.base_max_turn), ctl.base_max_turn)
        self.data.ctrl[self._base_act] = (vx, vy, turn)

    def _stop_base(self) -> None:
        self.data.ctrl[self._base_act] = 0.0

    def _aim_head(self, target: np.ndarray) -> None:
        x, y, yaw = self.data.qpos[self._base_qpos].tolist()
        cam_xy = (x + HEAD_OFFSET_X * math.cos(yaw), y + HEAD_OFFSET_X * math.sin(yaw))
        pitch = gaze_pitch(self.config.camera.height_m, cam_xy, target)
        self.data.ctrl[self._head_act] = pitch

    def _move_base(self, goal: np.ndarray, look: np.ndarray) -> bool:
        ctl = self.config.control

        def step() -> bool:
            dphi, jac = pose_potential(self.base_pose(), goal)
            self._command_base(control_basis_step(jac, dphi, ctl.base_gain))
            self._aim_head(look)
            speed = math.hypot(*self.data.qvel[self._base_qpos[:2]].tolist())
            return bool(
                math.hypot(dphi[0], dphi[1]) < ctl.base_tol and abs(dphi[2]) < 0.01 and speed < 0.05
            )

        done = self._run(step, ctl.grasp_timeout)
        self._stop_base()
        return done

    def _hand_targets(
        self, centre: np.ndarray, lateral: np.ndarray, offset: float | tuple[float, float]
    ) -> dict[str, np.ndarray]:
        left, right = (offset, offset) if np.isscalar(offset) else cast(tuple[float, float], offset)
        return {"left": centre + left * lateral, "right": centre - right * lateral}

    def _above(self, targets: dict[str, np.ndarray], centre: np.ndarray) -> dict[str, np.ndarray]:
        """The same hand targets lifted clear of the top of the cube (estimated from `centre`)."""
        clear = centre[2] + self.config.cube.size / 2 + HAND_RADIUS + 0.04
        return {h: np.array([p[0], p[1], max(p[2], clear)]) for h, p in targets.items()}

    def _arm_step(self, targets: dict[str, np.ndarray]) -> float:
        """One resolved-rate step per arm: q_ref = q + kappa J# (x* - x). Returns max error."""
        ctl = self.config.control
        worst = 0.0
        for hand in HANDS:
            err = targets[hand] - self.data.site_xpos[self._site[hand]]
            worst = max(worst, math.hypot(*err.tolist()))
            mujoco.mj_jacSite(self.model, self.data, self._jac, None, self._site[hand])
            jac = self._jac[:, self._arm_dof[hand]]
            dq = control_basis_step(jac, clip_norm(err, 0.05), ctl.arm_gain)
            q = self.data.qpos[self._arm_qpos[hand]]
            self.data.ctrl[self._arm_act[hand]] = q + [min(max(d, -0.1), 0.1) for d in dq.tolist()]
        return worst

    def _reach(self, targets: dict[str, np.ndarray], look: np.ndarray) -> bool:
        """Both hands to Cartesian targets; done when there and at rest (so a tare is clean)."""
        ctl = self.config.control
        dofs = np.concatenate([self._arm_dof[h] for h in HANDS])

        def step() -> bool:
            self._aim_head(look)
            err = self._arm_step(targets)
            return err < ctl.arm_tol and float(np.max(np.abs(self.data.qvel[dofs]))) < 0.02

        return self._run(step, ctl.grasp_timeout)

    def _home_arms(self) -> bool:
        ctl = self.config.control
        for hand, sign in zip(HANDS, (1.0, -1.0), strict=True):
            self.data.ctrl[self._arm_act[hand]] = (sign * ARM_HOME[0], ARM_HOME[1], ARM_HOME[2])

        def step() -> bool:
            err = max(
                float(
                    np.max(
                        np.abs(self.data.ctrl[self._arm_act[h]] - self.data.qpos[self._arm_qpos[h]])
                    )
                )
                for h in HANDS
            )
            return err < 0.02

        return self._run(step, ctl.grasp_timeout)

    def _squeeze(
        self,
        centre: np.ndarray,
        lateral: np.ndarray,
        open_offset: float,
        look: np.ndarray,
        samples: list[WrenchSample],
    ) -> bool:
        """Close both hands along the lateral axis until each presses with the target force.

        Force control on the hand offsets: d(offset)/dt = -k (F* - compression), capped at the
        squeeze speed; done when both hands hold F* within the tolerance, nearly at rest.
        """
        ctl = self.config.control
        half = self.config.cube.size / 2
        offsets = [open_offset, open_offset]
        closest = half + HAND_RADIUS - 0.06  # how far past the face a hand may push
        dt = self.model.opt.timestep
        held = {"ticks": 0, "n": 0, "missed": False}

        def step() -> bool:
            self._aim_head(look)
            wrenches = self._wrenches(noisy=False)
            held["n"] += 1
            if held["n"] % 10 == 0:
                samples.append(WrenchSample(self.sim_time, self._wrenches(noisy=True)))
            centroid = (wrenches[0].position + wrenches[1].position) / 2
            in_band = True
            for i, w in enumerate(wrenches):
                outward = w.position - centroid
                outward /= max(float(np.linalg.norm(outward)), 1e-9)
                error = ctl.squeeze_force - float(w.force @ outward)
                speed = float(
                    np.clip(ctl.squeeze_gain * error, -ctl.squeeze_speed, ctl.squeeze_speed)
                )
                offsets[i] = max(closest, offsets[i] - speed * dt)
                in_band = in_band and abs(error) < ctl.squeeze_tol
            if min(offsets) <= closest and all(
                np.linalg.norm(w.force) < ctl.contact_force for w in wrenches
            ):
                held["missed"] = True  # both hands closed on nothing: fail now
                return True
            for w in wrenches:
                magnitude = float(np.linalg.norm(w.force))
                if (
                    magnitude > 2 * ctl.contact_force
                    and abs(float(w.force @ lateral)) < ctl.squeeze_cos_min * magnitude
                ):
                    # Pressing on a face slanted to the squeeze (a cube seen corner-on): the
                    # squeeze would shove or tip the cube, never hold it. Stop now.
                    held["missed"] = True
                    return True
            self._arm_step(self._hand_targets(centre, lateral, (offsets[0], offsets[1])))
            still = (
                float(
                    np.max(
                        np.abs(self.data.qvel[np.concatenate([self._arm_dof[h] for h in HANDS])])
                    )
                )
                < 0.05
            )
            held["ticks"] = held["ticks"] + 1 if (in_band and still) else 0
            return held["ticks"] >= 10

        # Every physics step: the force law integrates the offsets with dt per tick.
        return self._run(step, ctl.grasp_timeout, period=1) and not held["missed"]

    def _retreat(
        self, centre: np.ndarray, lateral: np.ndarray, open_offset: float, look: np.ndarray
    ) -> bool:
        targets = self._hand_targets(centre, lateral, open_offset)
        ok = self._reach(targets, look)
        ok = self._reach(self._above(targets, look), look) and ok
        ok = self._home_arms() and ok
        ok = self._move_base(self._internal.pregrasp_base, look) and ok
        self._settle(self.config.control.settle_time, look)
        self._tare()
        return ok


def _check_angle(theta: float) -> float:
    try:
        value = float(theta)
    except (TypeError, ValueError) as exc:
        raise ActionError(f"theta must be a number, got {theta!r}") from exc
    if not math.isfinite(value) or not (-math.pi <= value < math.pi):
        raise ActionError(f"theta must be in [-pi, pi), got {theta!r}")
    return value


def _check_vector(value, name: str, length: int) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ActionError(f"{name} must be {length} numbers, got {value!r}") from exc
    if array.shape != (length,):
        raise ActionError(f"{name} must have length {length}, got {array.size}")
    if not np.all(np.isfinite(array)):
        raise ActionError(f"{name} must be finite, got {array.tolist()}")
    return array
