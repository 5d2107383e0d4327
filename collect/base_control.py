"""The base controllers: ORBIT's motion on the circle about the object, and a move to a pose."""

from __future__ import annotations

import math

import numpy as np

from atglab.angles import wrap_scalar
from collect.controllers import control_basis_step, orbit_potential, pose_potential
from collect.sim import Sim


class BaseControl:
    """Drives the base (and keeps the head on the object) through the simulator's actuators."""

    def __init__(self, sim: Sim) -> None:
        self.sim = sim

    def orbit(self, theta: float, centre: np.ndarray) -> bool:
        """Move on the circle of radius R about `centre` by theta, facing it. True if converged."""
        sim = self.sim
        ctl, noise = sim.config.control, sim.config.noise
        radius, slip, heading_err = ctl.orbit_radius, 0.0, 0.0
        if noise.enabled:  # the robot believes it went by theta; the world disagrees a little
            slip_std = max(noise.orbit_slip_min, noise.orbit_slip_per_rad * abs(theta))
            slip = float(sim.execution_rng.normal(0.0, slip_std))
            radius += float(sim.execution_rng.normal(0.0, noise.radius_error))
            heading_err = float(sim.execution_rng.normal(0.0, noise.heading_error))
        base = sim.base_pose()
        angle = math.atan2(base[1] - centre[1], base[0] - centre[0])
        goal = angle + theta + slip
        tracker = {"angle": angle}

        def step() -> bool:
            base = sim.base_pose()
            raw = math.atan2(base[1] - centre[1], base[0] - centre[0])
            tracker["angle"] += wrap_scalar(raw - tracker["angle"])  # unwrap continuously
            dphi, jac = orbit_potential(base, centre, radius, goal, tracker["angle"])
            dphi[2] += heading_err
            du = control_basis_step(jac, dphi, ctl.orbit_gain)
            sim.command_base(du)
            sim.aim_head(centre)
            speed = sim.base_speed()
            return (
                abs(dphi[0]) < ctl.orbit_tol_pos
                and abs(dphi[1]) * radius < ctl.orbit_tol_pos
                and abs(dphi[2]) < ctl.orbit_tol_angle
                and speed < 0.05
            )

        converged = sim.run(step, ctl.orbit_timeout)
        sim.stop_base()
        sim.settle(ctl.settle_time, centre)
        return converged

    def move_to(self, goal: np.ndarray, look: np.ndarray) -> bool:
        """The base to pose `goal` (x, y, yaw), the head on `look`. True if it got there."""
        sim = self.sim
        ctl = sim.config.control

        def step() -> bool:
            dphi, jac = pose_potential(sim.base_pose(), goal)
            sim.command_base(control_basis_step(jac, dphi, ctl.base_gain))
            sim.aim_head(look)
            speed = sim.base_speed()
            return bool(
                math.hypot(dphi[0], dphi[1]) < ctl.base_tol and abs(dphi[2]) < 0.01 and speed < 0.05
            )

        done = sim.run(step, ctl.grasp_timeout)
        sim.stop_base()
        return done
