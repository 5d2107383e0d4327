"""How LIFT holds and where PLACE(psi) lands the object: the face that ends up on top.

Run as `python -m bench.place [--object NAME] [--grasps N] [--seed S]`. From seeded random start
angles (an ORBIT each) a GRASP at a uniform rho in the GRASP box, noise on; every grasp that
holds is lifted, and every lift that holds is placed with the next psi of a stratified sweep of
[-pi, pi] (one draw per bin in turn). The controllers get the true centre, so this measures the
controllers alone. Prints the share of lifts that held, the wrists' vertical force against m g,
and per psi bin the face on top afterwards (where it was before the grasp, seen from the robot:
top, far = the face away from the robot, near, side, bottom), the object's yaw change and its
displacement, then the time per action (simulated, and wall).

The cost of each new action against an ORBIT, side by side: `--pairs K` cycles on a fresh world
(seed + 1), each an ORBIT of a quarter turn (alternating in sense, so the robot stays face-on)
then a centred GRASP, its LIFT and PLACE(0), every action with the observation that follows it;
`lift_over_orbit` and `place_over_orbit` are the medians over the cycles of the action's time over
that cycle's ORBIT's, in wall and in process CPU time (which counts the renderer's threads).
"""

from __future__ import annotations

import math
import time
from collections import Counter

import mujoco
import numpy as np

from atglab.cli import Parser
from atglab.objects import DEFAULT_OBJECT
from atglab.seeding import Stream, make_rng
from collect.config import WorldConfig
from collect.drift import pose_change
from collect.world import World

N_GRASPS = 160
BINS = 8
GRAVITY = 9.81


def _pose(world: World) -> tuple[np.ndarray, np.ndarray]:
    adr = world.sim.ix.cube_qpos
    q = world.data.qpos[adr : adr + 7]
    return q[:3].copy(), q[3:7].copy()


def _axes(quat: np.ndarray) -> np.ndarray:
    """The object's axes (columns) in the world frame."""
    out = np.zeros(9)
    mujoco.mju_quat2Mat(out, quat)
    return out.reshape(3, 3)


def face_up(quat: np.ndarray) -> int:
    """The object face (0 +x, 1 +y, 2 -x, 3 -y, 4 +z, 5 -z) whose normal is closest to +z."""
    axes = _axes(quat)
    normals = [axes[:, 0], axes[:, 1], -axes[:, 0], -axes[:, 1], axes[:, 2], -axes[:, 2]]
    return int(np.argmax([n[2] for n in normals]))


def where_was(face: int, quat: np.ndarray, yaw: float) -> str:
    """Where `face` pointed in the pose `quat`, seen from a robot heading `yaw`."""
    axes = _axes(quat)
    normal = [axes[:, 0], axes[:, 1], -axes[:, 0], -axes[:, 1], axes[:, 2], -axes[:, 2]][face]
    forward = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    lateral = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    scores = {
        "top": normal[2],
        "bottom": -normal[2],
        "far": normal @ forward,
        "near": -(normal @ forward),
        "side": abs(normal @ lateral),
    }
    return max(scores, key=lambda k: scores[k])


def main(n: int = N_GRASPS, obj: str = DEFAULT_OBJECT, seed: int = 1) -> None:
    world = World(WorldConfig(object=obj), seed=seed)
    rng = make_rng(seed, Stream.BENCH, 9)
    low, high = np.array(world.config.grasp_low), np.array(world.config.grasp_high)
    weight = world.object.mass * GRAVITY
    world.orbit(0.0, world.object_position())
    held, lifts, ratios, rises = 0, [], [], []
    bins: dict[int, list[tuple[str, float, float]]] = {b: [] for b in range(BINS)}
    times: dict[str, list[tuple[float, float]]] = {"GRASP": [], "LIFT": [], "PLACE": []}
    for _ in range(n):
        world.orbit(float(rng.uniform(-math.pi, math.pi)), world.object_position())
        before = _pose(world)
        centre = world.object_position()
        wall = time.perf_counter()
        result = world.grasp(low + rng.random(3) * (high - low), centre)
        times["GRASP"].append(
            (result.sim_time_end - result.sim_time_start, time.perf_counter() - wall)
        )
        if not world.grasping:
            continue
        held += 1
        wall = time.perf_counter()
        result = world.lift(centre)
        times["LIFT"].append(
            (result.sim_time_end - result.sim_time_start, time.perf_counter() - wall)
        )
        lifts.append(bool(result.lifted))
        load = [-(s.wrenches[0].force[2] + s.wrenches[1].force[2]) for s in result.samples]
        if not result.lifted:
            ratios.append(max(load, default=0.0) / weight)
            continue
        pos = world.sim.wrenches(noisy=False)  # noise-free: the bench draws no sensor noise
        ratios.append(-(pos[0].force[2] + pos[1].force[2]) / weight)
        rises.append(1000.0 * (world.object_position()[2] - before[0][2]))
        b = sum(len(rows) for rows in bins.values()) % BINS  # the bins in turn
        psi = -math.pi + (b + float(rng.random())) * 2 * math.pi / BINS
        yaw = world.base_pose()[2]
        wall = time.perf_counter()
        result = world.place(psi, centre)
        times["PLACE"].append(
            (result.sim_time_end - result.sim_time_start, time.perf_counter() - wall)
        )
        after = _pose(world)
        change = pose_change(*before, *after)
        up = where_was(face_up(after[1]), before[1], yaw)
        bins[b].append((up, math.degrees(change.yaw), 1000.0 * change.moved))
    world.close()
    _report(obj, n, held, lifts, ratios, rises, bins, times)


def _timed(world: World, action: str, *args) -> tuple[float, float]:
    """Wall and process CPU seconds of one world action and the observation after it."""
    wall, cpu = time.perf_counter(), time.process_time()
    getattr(world, action)(*args)
    world.observe()
    return time.perf_counter() - wall, time.process_time() - cpu


def _square_turn(world: World, turn: float) -> float:
    """The ORBIT theta that ends face-on to the face `turn` away from the current view (the
    cube's yaw corrects for the drift of earlier actions)."""
    w, x, y, z = _pose(world)[1]
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    base, cube = world.base_pose(), world.object_position()
    view = math.atan2(base[1] - cube[1], base[0] - cube[0]) + turn
    face = yaw + round((view - yaw) / (math.pi / 2)) * math.pi / 2
    return math.remainder(face - view + turn, 2 * math.pi)


def paired_costs(obj: str, seed: int, pairs: int) -> None:
    """Each new action's time over an ORBIT's, cycle by cycle (module docstring)."""
    world = World(WorldConfig(object=obj), seed=seed)
    world.orbit(_square_turn(world, 0.0), world.object_position())
    ratios: dict[str, list[tuple[float, float]]] = {"GRASP": [], "LIFT": [], "PLACE": []}
    for k in range(pairs):
        turn = math.pi / 2 if k % 2 == 0 else -math.pi / 2
        orbit = _timed(world, "orbit", _square_turn(world, turn), world.object_position())
        centre = world.object_position()
        costs = {"GRASP": _timed(world, "grasp", np.zeros(3), centre)}
        if world.grasping:
            costs["LIFT"] = _timed(world, "lift", centre)
            if world.lifted:
                costs["PLACE"] = _timed(world, "place", 0.0, centre)
            elif world.grasping:
                world.release(centre)
        for action, (wall, cpu) in costs.items():
            ratios[action].append((wall / orbit[0], cpu / max(orbit[1], 1e-9)))
    world.close()
    for action, rows in ratios.items():
        if rows:
            wall, cpu = np.median(rows, axis=0)
            name = action.lower()
            print(f"{name}_over_orbit: {wall:.2f} x wall, {cpu:.2f} x CPU ({len(rows)} cycles)")


def _report(obj, n, held, lifts, ratios, rises, bins, times) -> None:
    print(f"object: {obj}")
    print(f"grasps: {n} ({held} held)")
    print(f"lifts_held: {sum(lifts)}/{len(lifts)}")
    if ratios:
        print(f"lift_load_over_mg: {np.mean(ratios):.3f} mean, {np.min(ratios):.3f} min")
    if rises:
        low, high = np.min(rises), np.max(rises)
        print(f"lift_rise: {np.mean(rises):.1f} mm mean, {low:.1f} min, {high:.1f} max")
    for b, rows in bins.items():
        lo = -180 + b * 360 / BINS
        tag = f"place_psi_{lo:+.0f}_{lo + 360 / BINS:+.0f}"
        if not rows:
            print(f"{tag}: no places")
            continue
        faces = Counter(r[0] for r in rows)
        print(f"{tag}_up: " + ", ".join(f"{k} {v}" for k, v in sorted(faces.items())))
        print(f"{tag}_yaw: {np.mean([abs(r[1]) for r in rows]):.1f} deg mean abs")
        print(f"{tag}_moved: {np.mean([r[2] for r in rows]):.0f} mm mean")
    for action, rows in times.items():
        if rows:
            sim, wall = np.mean(rows, axis=0)
            print(f"{action.lower()}_time: {sim:.2f} s simulated, {1000 * wall:.0f} ms wall")


if __name__ == "__main__":
    parser = Parser(prog="python -m bench.place", description=__doc__)
    parser.add_argument("--grasps", type=int, default=N_GRASPS, help="number of grasps")
    parser.add_argument("--object", default=DEFAULT_OBJECT, help="catalogue object")
    parser.add_argument("--seed", type=int, default=1, help="world seed")
    parser.add_argument(
        "--pairs", type=int, default=20, help="cycles of the cost against an ORBIT (0: none)"
    )
    args = parser.parse_args()
    main(args.grasps, args.object, args.seed)
    if args.pairs:
        paired_costs(args.object, args.seed + 1, args.pairs)
