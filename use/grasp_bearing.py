"""GRASP's outcome given where the robot stands: p(s' | bearing phi, rho). Pure logic.

The aspect-level forward model (use.belief) gives one GRASP edge per (aspect, outcome), but
whether a grasp holds depends on the bearing within the aspect: face-on it holds, a third of
the region off-centre it does not (docs/planning.md). Here the library's GRASP experiences, each
with its bearing on the ring (learn.library.GraspSample), vote for their outcome with a kernel
weight in bearing and in rho,

    p(s' | phi, rho) = (sum_i w_i [s'_i = s'] + A base(s' | phi)) / (sum_i w_i + A),

shrunk towards base, the outcome shares of the aspect phi lies in (its GRASP edges' counts,
whatever the rho), with A pseudo-grasps; then the floor for outcomes never seen, as in
use.belief. Where nothing was tried the estimate is the aspect's share, not an edge density's
tail.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from learn.library import GraspSample
from learn.ring import Ring, grid, membership
from use.belief import BeliefConfig, Library, _likelihood
from use.ring_belief import RingLibrary


@dataclass(frozen=True)
class GraspKernel:
    bearing_std: float = math.radians(4.0)  # rad, added to each sample's own bearing std
    rho_std: tuple[float, float, float] = (0.05, 0.025, 0.07)  # m per axis: a quarter box
    prior_grasps: float = 1.0  # A: the pseudo-grasps of the aspect's outcome shares
    floor: float = 0.02  # share for outcomes never seen (use.belief.BeliefConfig.floor)


class BearingGrasp:
    """p(s' | phi, rho) over the vocabulary on the ring's cells (module docstring)."""

    def __init__(
        self,
        lib: Library,
        ring: Ring,
        samples: Sequence[GraspSample],
        cells: int,
        kernel: GraspKernel | None = None,
    ) -> None:
        self.lib, self.kernel, self.cells = lib, kernel or GraspKernel(), cells
        self.phi = grid(cells)
        k = len(lib.vocab)
        self.bearing = np.array([s.bearing for s in samples])
        self.spread = np.hypot([s.bearing_std for s in samples], self.kernel.bearing_std)
        self.rho = np.array([s.rho for s in samples]).reshape(len(samples), -1)
        self.onehot = np.zeros((len(samples), k))
        for i, s in enumerate(samples):
            self.onehot[i, lib.index(s.aspect_to)] = 1.0
        # base[j, s']: the GRASP outcome shares of the arcs at cell j, from the counts of the
        # aspect's GRASP edges (an arc without any: the grasp leaves the view as it was).
        shares = np.zeros((len(ring.labels), k))
        for a, label in enumerate(ring.labels):
            edges = lib.out[0].get((label, "GRASP"), ())
            for e in edges:
                shares[a, lib.index(e.aspect_to)] += e.n
            if not edges:
                shares[a, lib.index(label)] = 1.0
        shares /= shares.sum(axis=1, keepdims=True)
        self.base = membership(ring, cells) @ shares
        # The bearing weights do not depend on rho: one (cells x samples) matrix.
        d = np.mod(self.phi[:, None] - self.bearing[None, :] + math.pi, 2 * math.pi) - math.pi
        self.wphi = np.exp(-0.5 * (d / self.spread[None, :]) ** 2)

    def outcomes(self, rho: Sequence[float]) -> np.ndarray:
        """P[j, s'] = p(s' | phi = cell j, rho), rows summing to one."""
        kern = self.kernel
        if len(self.rho):
            z = (self.rho - np.asarray(rho, float)[None, :]) / np.asarray(kern.rho_std)[None, :]
            w = self.wphi * np.exp(-0.5 * (z**2).sum(axis=1))[None, :]
            votes = w @ self.onehot
            total = w.sum(axis=1, keepdims=True)
        else:
            votes, total = np.zeros_like(self.base), np.zeros((self.cells, 1))
        p = (votes + kern.prior_grasps * self.base) / (total + kern.prior_grasps)
        return (1.0 - kern.floor) * p + kern.floor / p.shape[1]


@dataclass(frozen=True)
class BearingRings(RingLibrary):
    """The ring library whose bearing filter reads a GRASP's outcome through p(z | phi, rho):
    a grasp that failed where grasps held moves the belief off those bearings."""

    grasp: BearingGrasp | None = None

    def observation(
        self, o: int, action: str | None, rho: Sequence[float], cfg: BeliefConfig
    ) -> np.ndarray:
        if action != "GRASP" or self.grasp is None or o != 0:
            return super().observation(o, action, rho, cfg)
        key = ("obs-bearing", tuple(float(v) for v in rho), cfg)
        m = self.cache.get(key)
        if m is None:
            k = len(self.lib.vocab)
            lmat = np.array([_likelihood(self.lib, z, cfg) for z in range(k)])  # [z, s']
            m = self.grasp.outcomes(rho) @ lmat.T
            m.setflags(write=False)
            self.cache[key] = m
        return m
