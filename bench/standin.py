"""A geometric stand-in for the ARcube world: the fast env the learner's tests and benchmarks use.

Not used by the product, and its numbers say nothing about the simulator. The model: a camera
orbits a cube with one tag on each of its 4 side faces (normals at 0, 90, 180, 270 deg). The view
angle phi decides the aspect: within +/-25 deg of a face normal only that face is seen ("ARtag:k",
50 deg sectors), between two normals both are ("ARtag:k ARtag:k+1", 40 deg sectors): 8 visual
aspects, as the paper's cube. Perception is noisy (phi jittered by `boundary_noise` before it is
classified) and ORBIT(theta) moves phi by theta plus `exec_noise`. GRASP succeeds when the grasp
centre is near the face centre line (|y| < 0.04 m, -0.05 < z < 0.10 m) and adds "| grasp" to the
aspect; RELEASE removes it.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pyarrow as pa

from atglab.angles import wrap
from atglab.schemas import EXPERIENCES
from atglab.seeding import Stream, make_rng
from learn import Learner, closed_loop, experience_row
from learn._actions import GRASP_TAG

_QUARTER = math.pi / 2
SINGLE_HALF_WIDTH = math.radians(25.0)
ASPECTS = tuple(f"ARtag:{k}" for k in range(4)) + tuple(
    f"ARtag:{k} ARtag:{(k + 1) % 4}" for k in range(4)
)


def aspect_index(phi: npt.ArrayLike) -> np.ndarray:
    """Index into ASPECTS of the view from angle(s) phi (noise-free)."""
    phi = np.asarray(phi, dtype=float)
    face = np.mod(np.round(phi / _QUARTER), 4).astype(int)
    off = wrap(phi - face * _QUARTER)
    two_face = 4 + np.where(off > 0, face, (face - 1) % 4)
    return np.where(np.abs(off) < SINGLE_HALF_WIDTH, face, two_face)


class StandIn:
    """A stateful env: `reset()` gives the first aspect, `env(aspect, action, rho)` the next."""

    def __init__(
        self, seed: int, boundary_noise: float = math.radians(2.0), exec_noise: float = 0.03
    ) -> None:
        self._rng = make_rng(seed, Stream.STANDIN)
        self.boundary_noise = boundary_noise
        self.exec_noise = exec_noise
        self.phi = 0.0
        self.holding = False

    def _observe(self) -> str:
        seen = ASPECTS[int(aspect_index(self.phi + self.boundary_noise * self._rng.normal()))]
        return f"{seen} {GRASP_TAG}" if self.holding else seen

    def reset(self) -> str:
        self.phi = float(self._rng.uniform(-math.pi, math.pi))
        self.holding = False
        return self._observe()

    def __call__(self, aspect: str, action: str, rho: np.ndarray) -> str:
        if action == "ORBIT":
            self.phi = float(wrap(self.phi + rho[0] + self.exec_noise * self._rng.normal()))
        elif action == "GRASP":
            self.holding = bool(abs(rho[1]) < 0.04 and -0.05 < rho[2] < 0.10)
        elif action == "RELEASE":
            self.holding = False
        else:
            raise ValueError(f"stand-in: unknown action {action!r}")
        return self._observe()


def make_standin(seed: int) -> tuple[str, StandIn]:
    """(first aspect, env) for `seed`."""
    env = StandIn(seed)
    return env.reset(), env


def ground_truth(resolution: int = 720) -> dict[tuple[str, str], float]:
    """Circular mean theta per ORBIT transition (s, s'), noise-free, over a dense grid of start
    angles and thetas (the empirical definition of design §5)."""
    grid = (np.arange(resolution) + 0.5) / resolution * 2 * math.pi - math.pi
    phi, theta = np.meshgrid(grid, grid, indexing="ij")
    pair = aspect_index(phi) * len(ASPECTS) + aspect_index(phi + theta)
    count = len(ASPECTS) ** 2
    c = np.bincount(pair.ravel(), weights=np.cos(theta).ravel(), minlength=count)
    s = np.bincount(pair.ravel(), weights=np.sin(theta).ravel(), minlength=count)
    seen = np.bincount(pair.ravel(), minlength=count) > 0
    means = wrap(np.arctan2(s, c))
    n = len(ASPECTS)
    return {(ASPECTS[i // n], ASPECTS[i % n]): float(means[i]) for i in np.flatnonzero(seen)}


def rollout(learner: Learner, env, aspect: str, steps: int, run_id: str = "standin") -> pa.Table:
    """Run `steps` select/act/update cycles and return them as an experiences table."""
    # A stand-in's move always completes (its controller converges by construction); no
    # object-centre estimate. Time is one simulated second per action.
    rows = [
        experience_row(
            run_id,
            t.step,
            t.selection,
            t.before,
            t.after,
            t.update,
            (t.step, t.step + 1),
            True,
            None,
        )
        for t in closed_loop(learner, env, aspect, steps)
    ]
    return pa.Table.from_pylist(rows, schema=EXPERIENCES)
