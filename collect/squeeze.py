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
        # Why the last squeeze failed ("slanted", "slipped", "nothing"; "" when it did not):
        # diagnostics only, never part of an observation.
        self.last_failure = ""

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
        # The base stands reach_distance behind the grasp point, but never nearer the perceived
        # centre than the standoff that clears the widest catalogue object: the robot is not
        # told what it grasps, and a chassis driven into a wide box shoves it.
        reach = max(ctl.reach_distance, ctl.base_standoff + float(rho[0]))
        approach = np.array([*(grasp_centre[:2] - reach * forward[:2]), yaw])
        open_offset = self.open_offset()

        # The tucked hands ride 0.47 m ahead of the base at the height of the object's middle: an
        # approach to a wide object would drive them into its side, so they are lifted first.
        ok = arms.reach(arms.above(arms.hand_positions(), centre), centre)
        ok = ok and self.base.move_to(approach, centre)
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
        """How far from the grasp centre each open hand waits: clear of the widest object.

        The robot is not told the object, so this is a world setting (`open_half_width`) that
        fits every catalogue entry, not the prior's cube size.
        """
        return self.sim.config.control.open_half_width

    def squeeze(
        self,
        centre: np.ndarray,
        lateral: np.ndarray,
        open_offset: float,
        look: np.ndarray,
        samples: list[WrenchSample],
    ) -> bool:
        """Close both hands on the object along the lateral axis without pushing it away.

        A guarded approach per hand: each closes at the approach speed until its wrist sensor
        reads the object pushing back, then holds a light touch force (the floor's friction keeps
        the object where it is) until the other hand touches too. Only then do both squeeze, each
        under force control (d offset/dt = -k (F_ref - compression)) towards one common target
        F_ref ramping up to F*, so the two forces stay equal and opposite and the object is held
        where it stood. Done when both hold F* within the tolerance, nearly at rest. Failed, at
        once, when a hand closes to the other without touching anything, presses on a face
        slanted to the squeeze, or the hands keep closing after both touched (the object is
        slipping out from between them).
        """
        self.last_failure = ""
        closing = _Closing(self, centre, lateral, open_offset, look, samples)
        # Every physics step: the force law integrates the offsets with dt per tick. The approach
        # gets the time to close the whole opening on top of the squeeze's own timeout.
        ctl = self.sim.config.control
        timeout = ctl.grasp_timeout + (open_offset - closing.closest) / ctl.approach_speed
        return self.sim.run(closing.step, timeout, period=1) and not closing.missed


class _Closing:
    """One squeeze as it closes, a physics step at a time (`Squeeze.squeeze` says how)."""

    def __init__(
        self,
        squeeze: Squeeze,
        centre: np.ndarray,
        lateral: np.ndarray,
        open_offset: float,
        look: np.ndarray,
        samples: list[WrenchSample],
    ) -> None:
        self.squeeze, self.sim, self.arms = squeeze, squeeze.sim, squeeze.arms
        self.ctl = self.sim.config.control
        self.centre, self.lateral, self.open_offset = centre, lateral, open_offset
        self.look, self.samples = look, samples
        self.offsets = [open_offset, open_offset]
        self.closest = HAND_RADIUS + self.ctl.hand_gap_min / 2  # a hand never closes past this
        self.dt = self.sim.model.opt.timestep
        self.outward = (lateral, -lateral)  # the left hand sits at +lateral, the right at -lateral
        self.touched = [False, False]
        self.ticks = 0
        self.n = 0
        self.missed = False
        self.ref = self.ctl.touch_force  # the common force target
        # The hands' real separation when both first touched (NaN until then).
        self.touch_width = math.nan

    def fail(self, reason: str) -> bool:
        self.missed = True
        self.squeeze.last_failure = reason
        return True

    def step(self) -> bool:
        """One physics step of the squeeze; True when it is done (held, or failed)."""
        sim, ctl = self.sim, self.ctl
        sim.aim_head(self.look)
        forces, positions = sim.contact_forces()
        self.n += 1
        if self.n % 10 == 0:
            self.samples.append(WrenchSample(sim.sim_time, sim.wrenches(noisy=True)))
        if self._slanted(forces):
            # Pressing on a face slanted to the squeeze (a cube seen corner-on) or on an
            # edge: the squeeze would shove or tip the object, never hold it.
            return self.fail("slanted")
        compression = [float(force @ self.outward[i]) for i, force in enumerate(forces)]
        if all(self.touched) and self._slipping(positions):
            return self.fail("slipped")
        for i in range(2):
            if not self._close(i, compression[i]):
                # Closed on nothing: the object is not between the hands.
                return self.fail("nothing")
        self.arms.step(
            self.arms.hand_targets(self.centre, self.lateral, (self.offsets[0], self.offsets[1]))
        )
        in_band = self.ref >= ctl.squeeze_force and all(
            abs(ctl.squeeze_force - c) < ctl.squeeze_tol for c in compression
        )
        still = self.arms.arm_speed() < 0.05
        self.ticks = self.ticks + 1 if (all(self.touched) and in_band and still) else 0
        return self.ticks >= 10

    def _slanted(self, forces: list[np.ndarray]) -> bool:
        ctl = self.ctl
        for force in forces:
            magnitude = float(np.linalg.norm(force))
            if (
                magnitude > 2 * ctl.contact_force
                and abs(float(force @ self.lateral)) < ctl.squeeze_cos_min * magnitude
            ):
                return True
        return False

    def _slipping(self, positions: list[np.ndarray]) -> bool:
        """Both hands touch: the common force target ramps up; True if the object slips out."""
        ctl = self.ctl
        self.ref = min(ctl.squeeze_force, self.ref + ctl.squeeze_ramp * self.dt)
        # The hands' real separation (the targets run ahead of them by the servos' give):
        # a rigid object yields a few millimetres at F*, an object slipping out more.
        width = float((positions[0] - positions[1]) @ self.lateral)
        if math.isnan(self.touch_width):
            self.touch_width = width
        return self.touch_width - width > ctl.squeeze_travel

    def _close(self, i: int, compression: float) -> bool:
        """Move hand i on by one step; False if it closed to the other without touching."""
        ctl = self.ctl
        # Contact is the object pushing the hand back along the squeeze axis; the arm's
        # own jolts (a newton or so, mostly vertical) must not count as a touch.
        self.touched[i] = self.touched[i] or compression > ctl.contact_force
        if self.touched[i]:
            error = self.ref - compression
            speed = min(max(ctl.squeeze_gain * error, -ctl.squeeze_speed), ctl.squeeze_speed)
            self.offsets[i] = min(
                self.open_offset, max(self.closest, self.offsets[i] - speed * self.dt)
            )
        else:  # the guarded approach, at constant speed
            self.offsets[i] = max(self.closest, self.offsets[i] - ctl.approach_speed * self.dt)
            if self.offsets[i] <= self.closest:
                return False
        return True
