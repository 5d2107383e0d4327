"""GRASP and RELEASE: approach, reach, the force-controlled squeeze, the verdict, the retreat."""

from __future__ import annotations

import math

import numpy as np

from collect.actions import WrenchSample
from collect.arm_control import ArmControl
from collect.base_control import BaseControl
from collect.scene import HAND_RADIUS
from collect.sim import Sim
from transform.tactile import TactilePercept, tactile_percept


class Squeeze:
    """The grasp between two flat hands: closed along the robot's lateral axis by force control."""

    def __init__(self, sim: Sim, base: BaseControl, arms: ArmControl) -> None:
        self.sim = sim
        self.base = base
        self.arms = arms

    def grasp(
        self, rho: np.ndarray, centre: np.ndarray
    ) -> tuple[bool, tuple[WrenchSample, ...], TactilePercept]:
        """Approach, place the hands at rho +/- half the width, squeeze, judge.

        Returns (valid, the wrench samples taken while squeezing, the tactile verdict).
        """
        sim, arms = self.sim, self.arms
        ctl = sim.config.control
        samples: list[WrenchSample] = []
        pregrasp = sim.base_pose()
        sim.book.pregrasp_base = pregrasp.copy()
        yaw = pregrasp[2]
        forward = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        lateral = np.array([-math.sin(yaw), math.cos(yaw), 0.0])  # towards the robot's left
        grasp_centre = centre + rho[0] * forward + rho[1] * lateral + np.array([0, 0, rho[2]])
        approach = np.array([*(grasp_centre[:2] - ctl.reach_distance * forward[:2]), yaw])
        open_offset = self.open_offset()

        ok = self.base.move_to(approach, centre)
        # Over the top, then down beside the faces: a straight reach from the tucked pose could
        # sweep a hand through the cube and push (or tip) it before the grasp has begun.
        targets = arms.hand_targets(grasp_centre, lateral, open_offset)
        ok = ok and arms.reach(arms.above(targets, centre), centre)
        ok = ok and arms.reach(targets, centre)
        sim.tare()
        ok = ok and self.squeeze(grasp_centre, lateral, open_offset, centre, samples)
        if ok:
            sim.settle(ctl.settle_time, centre)
        # The grasp is judged on the very reading the next observation reports, so the world's
        # verdict and perception's tactile feature (same function, same numbers) always agree.
        reading = sim.wrenches(noisy=True)
        percept = tactile_percept(
            reading[0].force,
            reading[1].force,
            reading[0].position,
            reading[1].position,
            sim.config.grasp_thresholds,
        )
        valid = ok and percept.valid
        if valid:
            sim.book.grasping = True
            sim.pending_wrenches = reading
        else:  # a failed grasp retreats to the pre-grasp pose at once
            arms.retreat(grasp_centre, lateral, open_offset, centre)
        return valid, tuple(samples), percept

    def release(self, look: np.ndarray | None) -> bool:
        """Open the hands and retreat to the pre-grasp base pose. True if every move converged.

        The head looks at `look`, or at the hands when no estimate is given.
        """
        sim = self.sim
        pos = (sim.hand_position("left") + sim.hand_position("right")) / 2
        yaw = sim.base_pose()[2]
        lateral = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        sim.book.grasping = False
        return self.arms.retreat(pos, lateral, self.open_offset(), pos if look is None else look)

    def open_offset(self) -> float:
        """How far from the grasp centre each open hand waits: clear of the cube's face."""
        half = self.sim.config.cube.size / 2
        return half + HAND_RADIUS + self.sim.config.control.hand_clearance

    def squeeze(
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
        sim, arms = self.sim, self.arms
        ctl = sim.config.control
        half = sim.config.cube.size / 2
        offsets = [open_offset, open_offset]
        closest = half + HAND_RADIUS - 0.06  # how far past the face a hand may push
        dt = sim.model.opt.timestep
        held = {"ticks": 0, "n": 0, "missed": False}

        def step() -> bool:
            sim.aim_head(look)
            wrenches = sim.wrenches(noisy=False)
            held["n"] += 1
            if held["n"] % 10 == 0:
                samples.append(WrenchSample(sim.sim_time, sim.wrenches(noisy=True)))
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
            arms.step(arms.hand_targets(centre, lateral, (offsets[0], offsets[1])))
            still = arms.arm_speed() < 0.05
            held["ticks"] = held["ticks"] + 1 if (in_band and still) else 0
            return held["ticks"] >= 10

        # Every physics step: the force law integrates the offsets with dt per tick.
        return sim.run(step, ctl.grasp_timeout, period=1) and not held["missed"]
