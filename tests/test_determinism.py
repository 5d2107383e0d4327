"""Every env standing for the world is a pure function of its seed: same seed equal, other differs.

One contract checker (`check_seed_determinism`) runs over the real MuJoCo World and
the analytic stand-in, each driven through the same short action sequence.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
import pytest

from bench.standin import StandIn
from collect.config import WorldConfig
from collect.world import World

THETAS = (0.7, -1.9, 2.4, 0.3)


def _equal(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.dtype == b.dtype and a.shape == b.shape and bool(np.array_equal(a, b))
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def check_seed_determinism(trace: Callable[[int], object], seed: int, other_seed: int) -> None:
    """Raise AssertionError unless `trace(seed)` repeats exactly and `trace(other_seed)` differs.

    `trace` runs a component from a fresh seed and returns what it produced (arrays, lists,
    scalars); the negative twin catches a component that ignores its seed.
    """
    first, again = trace(seed), trace(seed)
    if not _equal(first, again):
        raise AssertionError(f"two runs from seed {seed} differ")
    if _equal(first, trace(other_seed)):
        raise AssertionError(f"seeds {seed} and {other_seed} gave the same trace")


def _world_trace(seed: int) -> list[object]:
    with World(WorldConfig(), seed=seed) as world:
        centre = world.observe().object_pos
        world.orbit(THETAS[0], centre)
        world.grasp(np.array([0.02, 0.0, -0.03]), centre)
        if world.grasping:
            world.release()
        world.orbit(THETAS[1], centre)
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(world.model, spec))
        mujoco.mj_getState(world.model, world.data, state, spec)
        obs = world.observe()
        return [state, obs.rgb, obs.depth]


def _standin_trace(seed: int) -> list[object]:
    env = StandIn(seed)
    aspect = env.reset()
    trace: list[object] = [aspect]
    for theta in THETAS * 5:
        aspect = env(aspect, "ORBIT", np.array([theta]))
        trace += [aspect, env.phi]
    return trace


@pytest.mark.parametrize("trace", [_world_trace, _standin_trace], ids=["world", "standin"])
def test_same_seed_same_trace_other_seed_differs(trace) -> None:
    check_seed_determinism(trace, seed=11, other_seed=12)


def test_the_checker_catches_a_component_that_ignores_its_seed() -> None:
    with pytest.raises(AssertionError, match="gave the same trace"):
        check_seed_determinism(lambda seed: [np.zeros(3), "ARtag:0"], seed=1, other_seed=2)
    draws = iter(range(10))
    with pytest.raises(AssertionError, match="differ"):
        check_seed_determinism(lambda seed: next(draws), seed=1, other_seed=2)
