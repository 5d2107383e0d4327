"""LIFT and PLACE on the real simulator: the lift raises the object and loads the wrists with its
weight, PLACE(-pi/2) brings a side face up and PLACE(0) keeps the top, a lift that slips is an
outcome, and unavailable actions or bad parameters are refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from atglab.angles import wrap_scalar
from bench.place import face_up, paired_costs
from collect.config import LiftConfig, NoiseConfig, WorldConfig
from collect.world import ActionError, World

QUIET = WorldConfig(noise=NoiseConfig(enabled=False))
TOP = 4
FAR = 2  # the face opposite face 0, which the robot grasps face-on (tag 2 on -x)


def _cube_pose(world: World) -> tuple[np.ndarray, np.ndarray]:
    adr = world.sim.ix.cube_qpos
    return world.data.qpos[adr : adr + 3].copy(), world.data.qpos[adr + 3 : adr + 7].copy()


def _face_on_grasp(world: World) -> np.ndarray:
    """Orbit square to face 0 and grasp at the centre (a grasp that holds, docs/world.md)."""
    world.orbit(0.0, world.object_position())
    w, x, y, z = _cube_pose(world)[1]
    face = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    base, cube = world.base_pose(), world.object_position()
    view = math.atan2(base[1] - cube[1], base[0] - cube[0])
    world.orbit(wrap_scalar(face - view), cube)
    centre = world.object_position()
    assert world.grasp(np.zeros(3), centre).converged
    return centre


@pytest.fixture(scope="module")
def lifted() -> tuple[World, dict, np.ndarray, float]:
    """A world holding the lifted cube, its state, the centre and the cube's rest height."""
    world = World(QUIET, seed=0)
    centre = _face_on_grasp(world)
    rest = float(world.object_position()[2])
    result = world.lift(centre)
    assert result.lifted and result.converged
    yield world, world.get_state(), centre, rest
    world.close()


def test_lift_raises_the_cube_and_the_wrists_carry_its_weight(lifted) -> None:
    world, state, _, rest = lifted
    world.set_state(state)
    rise = world.object_position()[2] - rest
    assert abs(rise - world.config.lift.height) < 0.01
    left, right = world.sim.wrenches(noisy=False)
    weight = world.object.mass * 9.81
    assert abs(-(left.force[2] + right.force[2]) - weight) < 0.05 * weight
    assert world.lifted and world.grasping and world.available_actions() == ("PLACE",)


def test_only_place_is_available_while_lifted(lifted) -> None:
    world, state, centre, _ = lifted
    world.set_state(state)
    for act in (lambda: world.orbit(0.5, centre), world.release, lambda: world.lift(centre)):
        with pytest.raises(ActionError, match="not available while lifted"):
            act()
    for psi in (3.5, float("nan"), "abc"):
        with pytest.raises(ActionError, match="psi"):
            world.place(psi)  # type: ignore[arg-type]
    assert world.lifted


def test_place_a_quarter_turn_brings_a_side_up_and_no_turn_keeps_the_top(lifted) -> None:
    """Held face-on to face 0 (+x, tag 0 in the catalogue), PLACE(-pi/2) turns the far face,
    -x (tag 2), up; +pi/2 is clipped to the arms' +20 degrees and keeps the top, as psi = 0 does."""
    world, state, centre, _ = lifted
    world.set_state(state)
    result = world.place(-math.pi / 2, centre)
    assert result.converged and result.turn == world.config.lift.turn_min
    assert face_up(_cube_pose(world)[1]) == FAR
    assert not world.grasping and world.available_actions() == ("ORBIT", "GRASP")
    for psi in (math.pi / 2, 0.0):
        world.set_state(state)
        result = world.place(psi, centre)
        assert result.converged and result.turn <= world.config.lift.turn_max
        assert face_up(_cube_pose(world)[1]) == TOP
    assert abs(world.object_position()[2] - world.object.half[2]) < 0.002


def test_a_lift_that_slips_is_an_outcome() -> None:
    """The 40 kg ARbox slides out of the 15 N squeeze: LIFT reports it and retreats."""
    world = World(WorldConfig(noise=NoiseConfig(enabled=False), object="ARbox"), seed=0)
    try:
        centre = _face_on_grasp(world)
        rest = world.object_position()[2]
        result = world.lift(centre)
        assert result.lifted is False
        assert not world.grasping and world.available_actions() == ("ORBIT", "GRASP")
        assert abs(world.object_position()[2] - rest) < 0.002
    finally:
        world.close()


def test_lift_and_place_are_refused_when_not_available() -> None:
    world = World(QUIET, seed=2)
    try:
        with pytest.raises(ActionError, match="LIFT is not available while not grasping"):
            world.lift(world.object_position())
        with pytest.raises(ActionError, match="PLACE is not available"):
            world.place(0.0)
    finally:
        world.close()


@pytest.mark.parametrize(
    "field, value", [("height", 0.5), ("turn_min", 0.2), ("speed", float("nan"))]
)
def test_lift_config_ranges_are_checked(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=f"lift.{field}"):
        LiftConfig(**{field: value})


def test_the_cost_benchmark_pairs_each_new_action_with_an_orbit(capsys) -> None:
    paired_costs("ARcube", 2, 2)
    lines = capsys.readouterr().out.splitlines()
    names = [line.split(":")[0] for line in lines]
    assert names == ["grasp_over_orbit", "lift_over_orbit", "place_over_orbit"]
    assert all(line.endswith("(2 cycles)") for line in lines)  # every face-on grasp held
