"""GRASP leaves the object where it stood, and opens wide enough for every catalogue object.

The squeeze closes each hand until its wrist sensor reads contact and only then squeezes both with
one force (collect/squeeze.py): before, the first hand to touch pushed the cube ~10 N until the
second arrived (10 mm and 1 degree per grasp on average, bench.grasp_drift), and hands opened for
the 0.29 m cube came down on wider boxes and rolled them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from atglab.objects import load_catalogue
from atglab.seeding import Stream, make_rng
from collect.config import WorldConfig
from collect.drift import pose_change
from collect.scene import BASE_RADIUS, HAND_RADIUS
from collect.world import World

# The tolerance a grasp must meet (docs/world.md): per grasp (+ RELEASE when it held).
MAX_MOVED = 0.005  # m
MEAN_MOVED = 0.002  # m
MAX_YAW = math.radians(1.0)
MEAN_YAW = math.radians(0.3)
MAX_TILT = math.radians(1.0)


def _pose(world: World) -> tuple[np.ndarray, np.ndarray]:
    adr = world.sim.ix.cube_qpos
    return world.data.qpos[adr : adr + 3].copy(), world.data.qpos[adr + 3 : adr + 7].copy()


def _grasps(world: World, rhos: list[np.ndarray], seed: int) -> list[tuple[bool, object]]:
    """(held, pose change) per grasp, each from a seeded start angle, the true centre given."""
    rng = make_rng(seed, Stream.BENCH, 8)
    out = []
    for rho in rhos:
        world.orbit(float(rng.uniform(-math.pi, math.pi)), world.object_position())
        before = _pose(world)
        world.grasp(rho, world.object_position())
        held = world.grasping
        if held:
            world.release(world.object_position())
        out.append((held, pose_change(*before, *_pose(world))))
    return out


def test_the_open_hands_and_the_base_clear_every_catalogue_object() -> None:
    """The robot is not told the object: the opening and the standoff fit the widest entry."""
    control, low, high = WorldConfig().control, WorldConfig().grasp_low, WorldConfig().grasp_high
    rho_y = max(abs(low[1]), abs(high[1]))
    for name, spec in load_catalogue().items():
        corner = math.hypot(spec.half[0], spec.half[1])  # the object seen corner-on
        assert control.open_half_width - HAND_RADIUS > corner + rho_y, name
        assert control.base_standoff - BASE_RADIUS > corner, name


def test_off_centre_and_missing_grasps_leave_the_cube_where_it_stood() -> None:
    """Grasps across the box (off-centre in y, high and low, one above the cube) keep the cube
    within the tolerance; some hold and the one above the cube fails, touching nothing."""
    world = World(seed=1)
    try:
        rhos = [
            np.array(r)
            for r in (
                (0.0, 0.0, 0.0),
                (0.0, 0.05, 0.0),
                (0.0, -0.05, -0.05),
                (-0.08, 0.03, 0.05),
                (0.08, -0.03, -0.05),
                (0.05, 0.05, 0.10),
                (-0.05, -0.04, 0.15),
                (0.0, 0.0, 0.20),  # the hands pass over the top: nothing to grasp
            )
        ]
        results = _grasps(world, rhos, seed=1)
    finally:
        world.close()
    moved = np.array([c.moved for _, c in results])
    yaw = np.array([abs(c.yaw) for _, c in results])
    assert moved.max() <= MAX_MOVED and moved.mean() <= MEAN_MOVED, moved
    assert yaw.max() <= MAX_YAW and yaw.mean() <= MEAN_YAW, np.degrees(yaw)
    assert max(c.tilt for _, c in results) <= MAX_TILT
    assert any(held for held, _ in results)
    assert not results[-1][0]


def _bench_rhos(world: World, n: int) -> list[np.ndarray]:
    rng = make_rng(1, Stream.BENCH, 7)  # bench.grasp_drift's grasps
    low, high = np.array(world.config.grasp_low), np.array(world.config.grasp_high)
    return [low + rng.random(3) * (high - low) for _ in range(n)]


def test_the_grasp_that_flipped_the_slab_leaves_it_upright() -> None:
    """The second of these grasps turned the ARslab upside down (tilt 180 degrees, 0.74 m away)
    when the hands opened for the cube; now neither moves it."""
    world = World(WorldConfig(object="ARslab"), seed=1)
    try:
        results = _grasps(world, _bench_rhos(world, 2), seed=1)
    finally:
        world.close()
    assert max(c.tilt for _, c in results) <= MAX_TILT
    assert max(c.moved for _, c in results) <= MAX_MOVED


@pytest.mark.slow
@pytest.mark.parametrize("obj", ["ARslab", "ARbox"])
def test_grasps_do_not_tip_or_shove_a_wide_object(obj: str) -> None:
    """The boxes wider than the cube: hands opened for the cube came down on them and rolled
    them (the ARslab 5 times in these 40 grasps, by up to 180 degrees); now none tips or moves."""
    world = World(WorldConfig(object=obj), seed=1)
    try:
        results = _grasps(world, _bench_rhos(world, 40), seed=1)
    finally:
        world.close()
    assert max(c.tilt for _, c in results) <= MAX_TILT
    assert max(c.moved for _, c in results) <= MAX_MOVED


def test_the_squeeze_reads_the_same_forces_as_the_wrench_record() -> None:
    """`Sim.contact_forces`, read at every squeeze step, is `wrenches(noisy=False)` bit for bit."""
    world = World(seed=1)
    try:
        world.grasp(np.zeros(3), world.object_position())
        assert world.grasping  # face-on at the centre: the hands press on the cube
        forces, positions = world.sim.contact_forces()
        wrenches = world.sim.wrenches(noisy=False)
    finally:
        world.close()
    for force, position, wrench in zip(forces, positions, wrenches, strict=True):
        assert force.tobytes() == wrench.force.tobytes() and np.linalg.norm(force) > 1.0
        assert position.tobytes() == wrench.position.tobytes()
