"""How far a GRASP (and its RELEASE) moves the cube: per-grasp drift of its position and yaw.

Run as `python -m bench.grasp_drift [N]`. From seeded random start angles (an ORBIT each), a
uniform rho in the GRASP box, noise on; the cube's true pose (evaluation only) before the GRASP and
after the GRASP (and RELEASE, when it held). Prints the drift per grasp: mean and max of the
horizontal displacement and of the yaw change, for all grasps and for the ones that held.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from atglab.angles import wrap_scalar
from atglab.seeding import Stream, make_rng
from collect.world import World

N_GRASPS = 40


def _pose(world: World) -> tuple[np.ndarray, float]:
    adr = world.sim.ix.cube_qpos
    q = world.data.qpos[adr : adr + 7]
    return q[:2].copy(), 2.0 * math.atan2(q[6], q[3])  # yaw of a z-axis rotation quaternion


def main(n: int = N_GRASPS) -> None:
    world = World(seed=1)
    rng = make_rng(1, Stream.BENCH, 7)
    low, high = np.array(world.config.grasp_low), np.array(world.config.grasp_high)
    world.orbit(0.0, world.object_position())
    held, moved, turned = [], [], []
    for _ in range(n):
        world.orbit(float(rng.uniform(-math.pi, math.pi)), world.object_position())
        p0, y0 = _pose(world)
        world.grasp(low + rng.random(3) * (high - low), world.object_position())
        held.append(world.grasping)
        if world.grasping:
            world.release(world.object_position())
        p1, y1 = _pose(world)
        moved.append(1000.0 * float(np.linalg.norm(p1 - p0)))
        turned.append(abs(math.degrees(wrap_scalar(y1 - y0))))
    world.close()
    mm, deg, hold = np.array(moved), np.array(turned), np.array(held)
    print(f"grasps: {n} ({int(hold.sum())} held)")
    print(f"grasp_drift_mean: {mm.mean():.1f} mm")
    print(f"grasp_drift_max: {mm.max():.1f} mm")
    print(f"grasp_yaw_mean: {deg.mean():.2f} deg")
    print(f"grasp_yaw_max: {deg.max():.2f} deg")
    if hold.any():
        print(f"held_grasp_drift_max: {mm[hold].max():.1f} mm")
        print(f"held_grasp_yaw_max: {deg[hold].max():.2f} deg")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else N_GRASPS)
