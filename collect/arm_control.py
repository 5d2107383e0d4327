"""The arm controllers: both hands to Cartesian targets, home, and the retreat after a grasp."""

from __future__ import annotations

import math
from typing import cast

import mujoco
import numpy as np

from collect.base_control import BaseControl
from collect.controllers import clip_norm, control_basis_floats
from collect.scene import ARM_HOME, HAND_RADIUS, HANDS
from collect.sim import Sim


class ArmControl:
    """Resolved-rate control of both arms through the simulator's position servos."""

    def __init__(self, sim: Sim, base: BaseControl) -> None:
        self.sim = sim
        self.base = base
        self._jac = np.zeros((3, sim.model.nv))
        self._dofs = np.concatenate([sim.ix.arm_dof[h] for h in HANDS])

    def hand_targets(
        self, centre: np.ndarray, lateral: np.ndarray, offset: float | tuple[float, float]
    ) -> dict[str, np.ndarray]:
        """The hands either side of `centre` along `lateral`, `offset` (left, right) away."""
        left, right = (offset, offset) if np.isscalar(offset) else cast(tuple[float, float], offset)
        return {"left": centre + left * lateral, "right": centre - right * lateral}

    def hand_positions(self) -> dict[str, np.ndarray]:
        """Where the hands are now."""
        return {h: self.sim.hand_position(h) for h in HANDS}

    def above(self, targets: dict[str, np.ndarray], centre: np.ndarray) -> dict[str, np.ndarray]:
        """The same hand targets lifted clear of the top of the object (estimated from `centre`
        and the prior's size: every catalogue object is as tall as the cube)."""
        clear = centre[2] + self.sim.config.cube.size / 2 + HAND_RADIUS + 0.04
        return {h: np.array([p[0], p[1], max(p[2], clear)]) for h, p in targets.items()}

    def step(self, targets: dict[str, np.ndarray]) -> float:
        """One resolved-rate step per arm: q_ref = q + kappa J# (x* - x). Returns max error."""
        sim = self.sim
        ix, data = sim.ix, sim.data
        ctl = sim.config.control
        worst = 0.0
        for hand in HANDS:
            err = targets[hand] - data.site_xpos[ix.site[hand]]
            worst = max(worst, math.hypot(*err.tolist()))
            mujoco.mj_jacSite(sim.model, data, self._jac, None, ix.site[hand])
            jac = self._jac[:, ix.arm_dof[hand]]
            dq = control_basis_floats(jac, clip_norm(err, 0.05), ctl.arm_gain)
            q = data.qpos[ix.arm_qpos[hand]]
            data.ctrl[ix.arm_act[hand]] = q + [min(max(d, -0.1), 0.1) for d in dq]
        return worst

    def arm_speed(self) -> float:
        """The fastest arm joint's speed."""
        return float(np.max(np.abs(self.sim.data.qvel[self._dofs])))

    def reach(self, targets: dict[str, np.ndarray], look: np.ndarray) -> bool:
        """Both hands to Cartesian targets; done when there and at rest (so a tare is clean)."""
        sim = self.sim
        ctl = sim.config.control

        def step() -> bool:
            sim.aim_head(look)
            err = self.step(targets)
            return err < ctl.arm_tol and self.arm_speed() < 0.02

        return sim.run(step, ctl.grasp_timeout)

    def home(self) -> bool:
        """Both arms back to the tucked home pose."""
        sim = self.sim
        ix, data = sim.ix, sim.data
        for hand, sign in zip(HANDS, (1.0, -1.0), strict=True):
            data.ctrl[ix.arm_act[hand]] = (sign * ARM_HOME[0], ARM_HOME[1], ARM_HOME[2])

        def step() -> bool:
            err = max(
                float(np.max(np.abs(data.ctrl[ix.arm_act[h]] - data.qpos[ix.arm_qpos[h]])))
                for h in HANDS
            )
            return err < 0.02

        return sim.run(step, sim.config.control.grasp_timeout)

    def open(
        self, centre: np.ndarray, lateral: np.ndarray, open_offset: float, look: np.ndarray
    ) -> bool:
        """Move both hands straight out along `lateral` to `open_offset`, at the opening speed.

        Jumping the hand targets to the open pose made the arms whip (the first control steps
        commanded metres per second) and knocked the object the hands had just let go of.
        """
        sim = self.sim
        ctl = sim.config.control
        offsets = [
            float((sim.hand_position("left") - centre) @ lateral),
            float((centre - sim.hand_position("right")) @ lateral),
        ]
        step_size = ctl.open_speed * ctl.control_period * sim.model.opt.timestep

        def step() -> bool:
            sim.aim_head(look)
            for i in range(2):
                offsets[i] = min(open_offset, offsets[i] + step_size)
            self.step(self.hand_targets(centre, lateral, (offsets[0], offsets[1])))
            return min(offsets) >= open_offset

        return sim.run(step, ctl.grasp_timeout + open_offset / ctl.open_speed)

    def retreat(
        self, centre: np.ndarray, lateral: np.ndarray, open_offset: float, look: np.ndarray
    ) -> bool:
        """Open the hands, lift them over the object, back to the pre-grasp pose, tuck them."""
        sim = self.sim
        targets = self.hand_targets(centre, lateral, open_offset)
        ok = self.open(centre, lateral, open_offset, look)
        ok = self.reach(targets, look) and ok
        ok = self.reach(self.above(targets, look), look) and ok
        # Back off with the hands still lifted (the servos hold them) and tuck them only there:
        # tucked beside a wide object they would come down on it.
        ok = self.base.move_to(sim.book.pregrasp_base, look) and ok
        ok = self.home() and ok
        sim.settle(sim.config.control.settle_time, look)
        sim.tare()
        return ok
