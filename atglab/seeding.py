"""Seeding through one door: every random draw in atg-lab comes from a Generator made here.

A run has one integer seed. Each component of the run draws from its own child stream of that
seed, named in `Stream`: adding or removing draws in one component never shifts another, and no
two components can see correlated numbers. A new component gets a new member of `Stream`.
"""

from __future__ import annotations

import enum

import numpy as np


class Stream(enum.IntEnum):
    """The registry of child streams under a run's seed: one member per component that draws."""

    PLACEMENT = 1  # the world: where the object is put at reset
    EXECUTION = 2  # the world: base slip and heading error of each action
    SENSOR = 3  # the world: wrench noise
    POLICY = 4  # the learner: action type and random parameters
    COVERAGE = 5  # the learner: one Latin hypercube per (aspect, action type)
    STANDIN = 6  # the analytic stand-in world the learner tests run on (bench/standin.py)
    GROUND_TRUTH = 7  # the ground-truth builder's own draws (validation orbits)
    BENCH = 8  # benchmarks' action draws
    IDENTIFY = 9  # object identification: episode plan, random policy and monitor actions
    EPISODES = 10  # the Gymnasium environment: trial seeds of resets without a seed
    AGENT = 11  # the example Gymnasium agents' draws (docs/examples/gym_agents.py)
    OFFLINE = 12  # the offline world built from ground truth (start angle, slip)
    BOOTSTRAP = 13  # analysis: resampling trials for confidence intervals
    IMAGE_NOISE = 14  # the head camera's pixel and depth noise, one sub-stream per (frame, camera)
    PLAN = 15  # planning: episode placements and the random baseline's actions
    DISTURB = 16  # planning: the direction of a nudge and the sense of its turn
    LIFT_TRUTH = 17  # the lift ground truth's validation chains (view, rho, psi)


def _check_seed(seed: int) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    return int(seed)


def make_rng(seed: int, stream: Stream | None = None, *path: int) -> np.random.Generator:
    """A PCG64 Generator for `seed`, or for the child `stream` (and sub-`path`) under it.

    Library code always names its `Stream`; `make_rng(seed)` alone is for test data.
    """
    if stream is not None and not isinstance(stream, Stream):
        raise TypeError(f"stream must be an atglab.seeding.Stream, got {stream!r}")
    key = () if stream is None else (int(stream), *(int(p) for p in path))
    seq = np.random.SeedSequence(_check_seed(seed), spawn_key=key)
    return np.random.Generator(np.random.PCG64(seq))


def spawn_seeds(root_seed: int, n: int) -> list[int]:
    """`n` independent integer seeds derived from `root_seed` (e.g. one per trial)."""
    seq = np.random.SeedSequence(_check_seed(root_seed))
    return [int(child.generate_state(1, dtype=np.uint32)[0]) for child in seq.spawn(n)]
