"""Seeding through one door: every random draw in atg-lab comes from a Generator made here."""

from __future__ import annotations

import numpy as np


def _check_seed(seed: int) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    return int(seed)


def make_rng(seed: int, *path: int) -> np.random.Generator:
    """A PCG64 Generator for `seed`, or for the child stream `path` under it.

    `make_rng(s, 2)` and `make_rng(s, 3)` are independent streams, both fixed by `s`; components
    take their own child so that adding draws in one never shifts another.
    """
    seq = np.random.SeedSequence(_check_seed(seed), spawn_key=tuple(int(p) for p in path))
    return np.random.Generator(np.random.PCG64(seq))


def spawn_seeds(root_seed: int, n: int) -> list[int]:
    """`n` independent integer seeds derived from `root_seed` (e.g. one per trial)."""
    seq = np.random.SeedSequence(_check_seed(root_seed))
    return [int(child.generate_state(1, dtype=np.uint32)[0]) for child in seq.spawn(n)]
