"""Coverage samples: one Latin hypercube per (aspect, action type) over that action's box.

The paper introduces an LHS space per aspect node so that exploration covers each action's domain
(Action Selection). A batch of `batch` points is drawn with scipy's LatinHypercube, handed out in
order and redrawn when spent. Each (aspect, action type) has its own stream, keyed by a stable hash
of the aspect string (not discovery order), so two policies at the same aspect see the same
coverage sequence and adding an aspect never shifts another's samples.
"""

from __future__ import annotations

import hashlib

import numpy as np
from scipy.stats import qmc

from atglab.seeding import Stream, make_rng
from learn._actions import ActionSpace


def _aspect_words(aspect: str) -> tuple[int, int]:
    digest = hashlib.blake2b(aspect.encode(), digest_size=8).digest()
    return int.from_bytes(digest[:4], "little"), int.from_bytes(digest[4:], "little")


class _Hypercube:
    __slots__ = ("engine", "space", "batch", "points", "next")

    def __init__(self, engine: qmc.LatinHypercube, space: ActionSpace, batch: int) -> None:
        self.engine, self.space, self.batch = engine, space, batch
        self.points = np.empty((0, space.dim))
        self.next = 0


class Coverage:
    def __init__(self, seed: int, spaces: dict[str, ActionSpace], batch: int) -> None:
        self._seed = seed
        self._spaces = spaces
        self._type_index = {name: i for i, name in enumerate(sorted(spaces))}
        self._batch = batch
        self._cubes: dict[tuple[str, str], _Hypercube] = {}

    def _cube(self, aspect: str, action: str) -> _Hypercube:
        cube = self._cubes.get((aspect, action))
        if cube is None:
            rng = make_rng(
                self._seed, Stream.COVERAGE, self._type_index[action], *_aspect_words(aspect)
            )
            space = self._spaces[action]
            cube = _Hypercube(qmc.LatinHypercube(d=space.dim, rng=rng), space, self._batch)
            self._cubes[(aspect, action)] = cube
        return cube

    def next(self, aspect: str, action: str) -> np.ndarray:
        """The next coverage rho for `action` at `aspect` (empty for a parameterless action)."""
        space = self._spaces[action]
        if space.dim == 0:
            return np.empty(0)
        cube = self._cube(aspect, action)
        if cube.next == len(cube.points):
            cube.points = space.from_unit(cube.engine.random(cube.batch))
            cube.next = 0
        rho = cube.points[cube.next]
        cube.next += 1
        return space.project(rho)  # guards the half-open end against rounding
