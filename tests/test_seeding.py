"""Seeding: one registry of streams, and no two components of a run drawing from the same one."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from atglab.seeding import Stream, make_rng
from bench.standin import StandIn
from collect.config import WorldConfig
from collect.world import World
from learn import Learner, LearnerConfig

SEED = 5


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


def test_every_registered_stream_is_distinct() -> None:
    words = {s.name: first_word(make_rng(SEED, s)) for s in Stream}
    assert len(set(words.values())) == len(Stream), words
    assert first_word(make_rng(SEED)) not in words.values()


def test_first_word_does_not_advance() -> None:
    rng = make_rng(SEED, Stream.POLICY)
    word = first_word(rng)
    assert first_word(rng) == word
    assert int(rng.bit_generator.random_raw()) == word


def test_checker_names_the_shared_pair() -> None:
    with pytest.raises(ValueError, match="'a' and 'b' share"):
        check_streams_independent(
            {"a": make_rng(1, Stream.SENSOR), "b": make_rng(1, Stream.SENSOR)}
        )


def test_stream_must_come_from_the_registry() -> None:
    with pytest.raises(TypeError, match="Stream"):
        make_rng(SEED, 1)


def test_components_of_one_run_use_their_own_streams() -> None:
    """World, policy, coverage and stand-in, all given the same trial seed, never share a stream."""
    with World(WorldConfig(), seed=SEED) as world:
        placement, execution, sensor = world.sim.rngs()
        learner = Learner(LearnerConfig(policy="random"), actions=("ORBIT",), seed=SEED)
        coverage = make_rng(SEED, Stream.COVERAGE, 0, 0, 0)
        check_streams_independent(
            {
                "placement": placement,
                "execution": execution,
                "sensor": sensor,
                "policy": learner._policy._rng,
                "coverage": coverage,
                "standin": StandIn(SEED)._rng,
            }
        )


def test_random_policy_is_not_the_execution_noise() -> None:
    """The defect once measured: the random theta equalled -pi + 2 pi u of the execution stream."""
    learner = Learner(LearnerConfig(policy="random"), actions=("ORBIT",), seed=SEED)
    thetas = [float(learner.select("ARtag:0").rho[0]) for _ in range(20)]
    execution = make_rng(SEED, Stream.EXECUTION)
    leaked = [-math.pi + 2 * math.pi * execution.random() for _ in range(20)]
    assert abs(np.corrcoef(thetas, leaked)[0, 1]) < 0.9
    assert not np.allclose(thetas, leaked)
