"""LIFT and PLACE: the squeezed object raised, turned about the hands' axis and set down.

The arms have three joints and sphere hands, no wrist. A hand's spin about the hands' axis (the
robot's lateral axis) is its forearm's angle beta = shoulder pitch + elbow, and the contacts'
torsional friction turns the held object with it; so the controller plans in the planar arm's
(pitch, beta) and turns the object by changing beta. beta and the hand's height fix how far ahead
of the base the hands are, so the holonomic base follows: it keeps the object over the floor
spot it was lifted from while the arms go up, down and turn. Both phases keep the squeeze's force
law (`d offset/dt = -k (F* - compression)`) running, so the grip holds F* while the weight loads
the hands.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from collect.actions import WrenchSample
from collect.arm_control import ArmControl
from collect.base_control import BaseControl
from collect.controllers import control_basis_step, pose_potential
from collect.scene import BASE_RADIUS, FOREARM, HAND_RADIUS, HANDS, SHOULDER_OFFSET, UPPER_ARM
from collect.sim import Sim
from transform.tactile import TactilePercept, tactile_percept

ELBOW_RANGE = (-2.6, 0.2)  # the elbow joint's range (collect/scene.py)
PITCH_LIMIT = 1.7  # the shoulder pitch joint's range is +/- this
JOINT_MARGIN = 0.1  # rad kept from every joint limit


@dataclass(frozen=True)
class ArmShape:
    """Both arms' planar shape: shoulder pitch and forearm angle beta (down from horizontal)."""

    pitch: float
    beta: float

    @property
    def reach(self) -> float:
        """The hand's horizontal distance from the shoulder, in the arm's vertical plane."""
        return UPPER_ARM * math.cos(self.pitch) + FOREARM * math.cos(self.beta)

    @property
    def height(self) -> float:
        """The hand's height above the floor."""
        return SHOULDER_OFFSET[2] - UPPER_ARM * math.sin(self.pitch) - FOREARM * math.sin(self.beta)


def pitch_range(beta: float) -> tuple[float, float]:
    """The shoulder pitches that hold the forearm at beta within the joints' ranges."""
    low = max(-PITCH_LIMIT, beta - ELBOW_RANGE[1]) + JOINT_MARGIN
    high = min(PITCH_LIMIT, beta - ELBOW_RANGE[0]) - JOINT_MARGIN
    return low, high


def pitch_at_height(height: float, beta: float) -> float:
    """The shoulder pitch that puts the hand at `height` with the forearm at beta (clipped)."""
    sine = (SHOULDER_OFFSET[2] - height - FOREARM * math.sin(beta)) / UPPER_ARM
    return math.asin(min(max(sine, -1.0), 1.0))


def pitch_for_reach(reach: float, beta: float) -> float:
    """The largest pitch (lowest hand) whose hand is at least `reach` from the shoulder."""
    cosine = (reach - FOREARM * math.cos(beta)) / UPPER_ARM
    return math.acos(min(max(cosine, -1.0), 1.0))


class Carry:
    """The squeezed object carried along a path of arm shapes, the base following."""

    def __init__(self, sim: Sim, base: BaseControl, arms: ArmControl, look: np.ndarray) -> None:
        self.sim, self.base, self.arms, self.look = sim, base, arms, look
        self.ctl = sim.config.control
        self.base0 = sim.base_pose()
        yaw = float(self.base0[2])
        self.forward = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        self.lateral = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        left, right = sim.hand_position("left"), sim.hand_position("right")
        mid = (left + right) / 2
        self.centre_y = float((mid[:2] - self.base0[:2]) @ self.lateral[:2])
        self.offsets = [float((left - mid) @ self.lateral), float((mid - right) @ self.lateral)]
        self.closest = HAND_RADIUS + self.ctl.hand_gap_min / 2
        self.shape = shape_of(sim)
        self.ahead0 = self.ahead(self.shape)
        self.lost = 0

    def ahead(self, shape: ArmShape) -> float:
        """How far ahead of the base the hands' centre is with the arms in `shape`."""
        return float(np.mean([self._hand(shape, i)[0] for i in range(2)]))

    def _hand(self, shape: ArmShape, i: int) -> tuple[float, float, float]:
        """Hand i in the base frame (x forward, y left, z up): its lateral place is the squeeze's,
        the shoulder yaw takes up the difference to the shoulder."""
        side = 1.0 if i == 0 else -1.0
        y = self.centre_y + side * self.offsets[i]
        sideways = y - side * SHOULDER_OFFSET[1]
        x = SHOULDER_OFFSET[0] + math.sqrt(max(shape.reach**2 - sideways**2, 1e-6))
        return x, y, shape.height

    def follow(
        self,
        path: Callable[[float], ArmShape],
        duration: float,
        samples: list[WrenchSample],
        hold: float = 0.0,
    ) -> bool:
        """Carry along path(s), s from 0 to 1 over `duration`, then hold it for `hold` s.

        True when the arms got there; False if they did not in time or the hands lost the object
        (both read no compression for 0.1 s)."""
        sim, ctl = self.sim, self.ctl
        dt = sim.model.opt.timestep
        start = sim.sim_time
        ticks = [0]

        def step() -> bool:
            s = min(1.0, (sim.sim_time - start) / duration) if duration > 0 else 1.0
            self.shape = path(s)
            back = self.ahead0 - self.ahead(self.shape)  # the base keeps the object's spot
            goal = self.base0 + back * self.forward
            dphi, jac = pose_potential(sim.base_pose(), goal)
            sim.command_base(control_basis_step(jac, dphi, ctl.base_gain))
            sim.aim_head(self.look)
            forces, _ = sim.contact_forces()
            outward = (self.lateral, -self.lateral)
            compression = [float(f @ outward[i]) for i, f in enumerate(forces)]
            self.lost = self.lost + 1 if max(compression) < ctl.contact_force else 0
            for i in range(2):
                error = ctl.squeeze_force - compression[i]
                speed = min(max(ctl.squeeze_gain * error, -ctl.squeeze_speed), ctl.squeeze_speed)
                self.offsets[i] = min(
                    ctl.open_half_width, max(self.closest, self.offsets[i] - speed * dt)
                )
            targets = self._targets()
            self.arms.step(targets)
            ticks[0] += 1
            if ticks[0] % 10 == 0:
                samples.append(WrenchSample(sim.sim_time, sim.wrenches(noisy=True)))
            if self.lost >= 20:
                return True
            # The squeeze keeps the targets inside the object along the lateral axis: the
            # arms have arrived when they are there in the other two directions.
            arrived = s >= 1.0 and self._off_axis(targets) < ctl.arm_tol
            arrived = arrived and self.arms.arm_speed() < 0.05
            return arrived and sim.sim_time - start >= duration + hold

        opt = sim.model.opt
        solver = opt.noslip_iterations
        opt.noslip_iterations = sim.config.lift.noslip_iterations
        try:
            done = sim.run(step, duration + hold + ctl.grasp_timeout, period=1)
        finally:
            opt.noslip_iterations = solver
        sim.stop_base()
        return done and self.lost < 20

    def _targets(self) -> dict[str, np.ndarray]:
        """The hands' world targets from the base's actual pose, so the arms take the planned
        shape wherever the following base is."""
        x0, y0, yaw = self.sim.base_pose().tolist()
        c, s = math.cos(yaw), math.sin(yaw)
        out = {}
        for i, hand in enumerate(HANDS):
            x, y, z = self._hand(self.shape, i)
            out[hand] = np.array([x0 + c * x - s * y, y0 + s * x + c * y, z])
        return out

    def _off_axis(self, targets: dict[str, np.ndarray]) -> float:
        """The hands' largest distance from their targets, across the squeeze axis."""
        worst = 0.0
        for hand in HANDS:
            err = targets[hand] - self.sim.hand_position(hand)
            worst = max(worst, float(np.linalg.norm(err - (err @ self.lateral) * self.lateral)))
        return worst

    def centre(self) -> np.ndarray:
        return (self.sim.hand_position("left") + self.sim.hand_position("right")) / 2


def shape_of(sim: Sim) -> ArmShape:
    """The arms' planar shape now, averaged over the two (they move as mirror images)."""
    q = [sim.data.qpos[sim.ix.arm_qpos[h]] for h in HANDS]
    pitch = float(np.mean([a[1] for a in q]))
    return ArmShape(pitch, float(np.mean([a[1] + a[2] for a in q])))


class LiftPlace:
    """LIFT and PLACE for `World` (docs/world.md says what each does and why)."""

    def __init__(self, sim: Sim, base: BaseControl, arms: ArmControl) -> None:
        self.sim, self.base, self.arms = sim, base, arms

    def lift(
        self, centre: np.ndarray
    ) -> tuple[bool, bool, tuple[WrenchSample, ...], TactilePercept]:
        """Raise the squeezed object by `lift.height`, the forearms' angle kept.

        Returns (converged, lifted, samples, the tactile verdict at the end). `lifted` is the
        world's report that the object left the floor with the hands (its centre rose by at least
        half the height) and is still squeezed; a lift that did not hold retreats at once.
        """
        sim, cfg = self.sim, self.sim.config.lift
        samples: list[WrenchSample] = []
        carry = Carry(sim, self.base, self.arms, centre)
        hands = carry.centre()
        axis = np.array([carry.forward[:2] @ (centre - hands)[:2], centre[2] - hands[2]])
        start, z0 = carry.shape, sim.object_position()[2]

        def path(s: float) -> ArmShape:
            pitch = pitch_at_height(start.height + s * cfg.height, start.beta)
            low, high = pitch_range(start.beta)
            return ArmShape(min(max(pitch, low), high), start.beta)

        ok = carry.follow(path, cfg.height / cfg.speed, samples, hold=cfg.hold_time)
        percept = self._percept()
        # Not percept.valid: the hands now carry the weight, which is the force residual.
        lifted = (
            ok
            and sim.object_position()[2] - z0 >= cfg.height / 2
            and min(percept.compression) > sim.config.grasp_thresholds.min_compression
        )
        if lifted:
            sim.book.lifted = True
            sim.book.lift_axis = axis
        else:
            sim.book.grasping = False
            self._retreat(centre)
        return ok, lifted, tuple(samples), percept

    def place(self, psi: float, look: np.ndarray | None) -> tuple[bool, float]:
        """Turn the lifted object about the hands' axis, set it down, release, retreat.

        The turn is psi clipped to [turn_min, turn_max], what the forearms reach while holding
        the object clear of the chassis; the object is lowered at that angle until its lowest
        point (the prior's cube about the centre the robot grasped) is `clearance` above the
        floor, or as low as the arms reach at that angle, and released: gravity does the rest.
        Returns (converged, the turn made).
        """
        sim, cfg = self.sim, self.sim.config.lift
        samples: list[WrenchSample] = []
        hands = (sim.hand_position("left") + sim.hand_position("right")) / 2
        look = hands if look is None else look
        carry = Carry(sim, self.base, self.arms, look)
        turn = cfg.turn(psi)
        start = carry.shape
        beta = start.beta + turn
        x_min = BASE_RADIUS + math.sqrt(2) * sim.config.cube.size / 2 + 0.03
        reach_min = x_min - SHOULDER_OFFSET[0]

        def turning(s: float) -> ArmShape:
            b = start.beta + s * turn
            low, high = pitch_range(b)
            high = min(high, pitch_for_reach(reach_min, b)) if s > 0 else high
            pitch = pitch_at_height(start.height, b)
            return ArmShape(min(max(pitch, low), max(low, high)), b)

        ok = carry.follow(turning, abs(turn) / cfg.turn_rate, samples)
        top = carry.shape
        goal = ArmShape(self._lowest_pitch(beta, turn, reach_min), beta)
        duration = abs(top.height - goal.height) / cfg.speed

        def lowering(s: float) -> ArmShape:
            return ArmShape(top.pitch + s * (goal.pitch - top.pitch), beta)

        ok = carry.follow(lowering, duration, samples) and ok
        centre, lateral = carry.centre(), carry.lateral
        sim.book.grasping = False
        sim.book.lifted = False
        # The hands let go by `release_gap` each, not to RELEASE's full opening: with the
        # forearms down the arms are near full stretch, where the full opening is out of reach.
        width = max(carry.offsets) + cfg.release_gap
        ok = self.arms.open(centre, lateral, width, look) and ok
        sim.settle(cfg.rest_time, look)
        ok = self.arms.retreat(centre, lateral, width, look) and ok
        return ok, turn

    def _lowest_pitch(self, beta: float, turn: float, reach_min: float) -> float:
        """The pitch that sets the object down with the forearms at beta: its lowest point
        `clearance` above the floor, within the joints' ranges and clear of the chassis."""
        sim = self.sim
        half = sim.config.cube.size / 2
        ahead, up = (float(v) for v in sim.book.lift_axis)
        c, s = math.cos(turn), math.sin(turn)
        # The object turns about the lateral axis: the top tips forward for turn > 0.
        centre_up = -ahead * s + up * c
        floor = sim.config.lift.clearance + half * (abs(c) + abs(s)) - centre_up
        low, high = pitch_range(beta)
        pitch = min(pitch_at_height(floor, beta), high, pitch_for_reach(reach_min, beta))
        return max(pitch, low)

    def _percept(self) -> TactilePercept:
        reading = self.sim.wrenches(noisy=True)
        self.sim.pending_wrenches = reading
        return tactile_percept(
            reading[0].force,
            reading[1].force,
            reading[0].position,
            reading[1].position,
            self.sim.config.grasp_thresholds,
        )

    def _retreat(self, look: np.ndarray) -> None:
        sim = self.sim
        centre = (sim.hand_position("left") + sim.hand_position("right")) / 2
        yaw = sim.base_pose()[2]
        lateral = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        sim.book.lifted = False
        sim.pending_wrenches = None
        self.arms.retreat(centre, lateral, sim.config.control.open_half_width, look)
