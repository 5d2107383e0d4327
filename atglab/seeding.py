"""Seeding through one door: every random draw in atg-lab comes from a Generator made here.

A run has one integer seed. Each component of the run draws from its own child stream of that
seed, named in `Stream`: adding or removing draws in one component never shifts another, and no
two components can see correlated numbers. A new component gets a new member of `Stream`.
"""

from __future__ import annotations

import copy
import enum
from collections.abc import Callable

import numpy as np


class Stream(enum.IntEnum):
    """The registry of child streams under a run's seed: one member per component that draws."""

    PLACEMENT = 1  # the world: where the object is put at reset
    EXECUTION = 2  # the world: base slip and heading error of each action
    SENSOR = 3  # the world: wrench noise
    POLICY = 4  # the learner: action type and random parameters
    COVERAGE = 5  # the learner: one Latin hypercube per (aspect, action type)
    STANDIN = 6  # the analytic stand-in world used to design rules
    GROUND_TRUTH = 7  # the ground-truth builder's own draws (validation orbits)
    BENCH = 8  # benchmarks' action draws
    IDENTIFY = 9  # object identification: episode plan, random policy and monitor actions
    EPISODES = 10  # the Gymnasium environment: trial seeds of resets without a seed
    AGENT = 11  # the example Gymnasium agents' draws (docs/examples/gym_agents.py)
    OFFLINE = 12  # the offline world built from ground truth (start angle, slip)
    BOOTSTRAP = 13  # analysis: resampling trials for confidence intervals
    IMAGE_NOISE = 14  # the head camera's pixel and depth noise, one sub-stream per (frame, camera)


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


def first_word(rng: np.random.Generator) -> int:
    """The next raw 64-bit word `rng` would give, without advancing it."""
    return int(copy.deepcopy(rng.bit_generator).random_raw())


def check_streams_independent(rngs: dict[str, np.random.Generator]) -> None:
    """Raise ValueError naming two components whose generators are at the same stream position."""
    seen: dict[int, str] = {}
    for name, rng in rngs.items():
        word = first_word(rng)
        if word in seen:
            raise ValueError(f"components {seen[word]!r} and {name!r} share a random stream")
        seen[word] = name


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


def spawn_seeds(root_seed: int, n: int) -> list[int]:
    """`n` independent integer seeds derived from `root_seed` (e.g. one per trial)."""
    seq = np.random.SeedSequence(_check_seed(root_seed))
    return [int(child.generate_state(1, dtype=np.uint32)[0]) for child in seq.spawn(n)]
