"""The Aspect Transition Graph: aspect nodes and (s, action type, s') edges (design §3).

An edge keeps every rho that produced it (the paper's non-parametric store), its count and the
Gaussian fitted to them. The edge's Sigma is the sample covariance (angular variance for ORBIT)
once n >= 2; for n = 1 a sample covariance does not exist, so Sigma is the action's prior width
(`ActionSpace.prior_cov`), the "arbitrarily wide Gaussian" of the paper. Values live elsewhere
(_values.QTable) so that the graph update never depends on the reward or the policy.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from learn._actions import LIFT, PLACE, ActionSpace, is_grasping
from learn._gaussian import RunningCircular, RunningGaussian

EdgeKey = tuple[str, str, str]  # (aspect_from, action, aspect_to)


class Node:
    __slots__ = ("aspect", "first_step", "visits")

    def __init__(self, aspect: str, first_step: int) -> None:
        self.aspect = aspect
        self.first_step = first_step
        self.visits = 0  # experiences that started here (times the robot acted from this aspect)


class Edge:
    __slots__ = ("key", "first_step", "rhos", "sigma", "_fit", "_prior")

    def __init__(self, key: EdgeKey, space: ActionSpace, prior: np.ndarray, first_step: int):
        self.key = key
        self.first_step = first_step
        self.rhos: list[np.ndarray] = []
        self._fit = RunningCircular() if space.circular else RunningGaussian(space.dim)
        self._prior = prior
        self.sigma = prior  # cached: the reward needs Sigma before and after each sample

    @property
    def n(self) -> int:
        return self._fit.n

    @property
    def mu(self) -> np.ndarray:
        return self._fit.mean()

    def push(self, rho: np.ndarray) -> None:
        self.rhos.append(rho)
        self._fit.push(rho)
        self.sigma = self._fit.sample_cov() if self._fit.n >= 2 else self._prior


@dataclass(frozen=True, slots=True)
class Observed:
    """What one experience did to the graph: the reward functions read this."""

    edge: Edge
    new_edge: bool
    new_node: bool
    sigma_before: np.ndarray
    sigma_after: np.ndarray
    prior: np.ndarray


class ATG:
    """Directed multigraph over aspect strings; insertion-ordered, so iteration is deterministic."""

    def __init__(self, spaces: Mapping[str, ActionSpace], prior_width: float) -> None:
        self.spaces = dict(spaces)
        self._priors = {name: s.prior_cov(prior_width) for name, s in self.spaces.items()}
        self.nodes: dict[str, Node] = {}
        self.edges: dict[EdgeKey, Edge] = {}
        self.out: dict[str, list[Edge]] = {}  # out-edges per node, for O(out-degree) maxima
        # Orientations: aspects joined by edges on the floor (ORBIT, GRASP, RELEASE) share a
        # resting orientation. LIFT and PLACE do not join: PLACE can turn the object over, and
        # one lifted aspect (a single tag of the raised cube) follows views of several
        # orientations. Union-find, with each root's count of visual aspects.
        self._parent: dict[str, str] = {}
        self._visual: dict[str, int] = {}

    def _node(self, aspect: str, step: int) -> bool:
        if aspect in self.nodes:
            return False
        self.nodes[aspect] = Node(aspect, step)
        self.out[aspect] = []
        self._parent[aspect] = aspect
        self._visual[aspect] = 0 if is_grasping(aspect) else 1
        return True

    def _root(self, aspect: str) -> str:
        parent = self._parent
        while parent[aspect] != aspect:
            parent[aspect] = parent[parent[aspect]]  # path halving
            aspect = parent[aspect]
        return aspect

    def _join(self, a: str, b: str) -> None:
        ra, rb = self._root(a), self._root(b)
        if ra != rb:
            self._parent[rb] = ra
            self._visual[ra] += self._visual.pop(rb)

    def orientation_visual(self, aspect: str) -> int:
        """Visual aspects known in `aspect`'s resting orientation: those an ORBIT from it may
        reach (every visual aspect unless a PLACE has led to another orientation); 0 for an
        aspect not in the graph yet."""
        if aspect not in self._parent:
            return 0
        return self._visual[self._root(aspect)]

    def observe(self, s: str, action: str, rho: np.ndarray, s2: str, step: int) -> Observed:
        """Add the experience <s, action, rho, s'>; rho must already be projected to the box."""
        space = self.spaces[action]
        if rho.shape != (space.dim,):
            raise ValueError(f"{action} takes {space.dim} parameters, got shape {rho.shape}")
        new_node = self._node(s, step) | self._node(s2, step)  # both calls must run
        self.nodes[s].visits += 1
        key = (s, action, s2)
        edge = self.edges.get(key)
        new_edge = edge is None
        if edge is None:
            edge = Edge(key, space, self._priors[action], step)
            self.edges[key] = edge
            self.out[s].append(edge)
            if action not in (LIFT, PLACE):
                self._join(s, s2)
        before = edge.sigma
        edge.push(rho)
        return Observed(edge, new_edge, new_node, before, edge.sigma, self._priors[action])

    def prior(self, action: str) -> np.ndarray:
        """The action's n = 1 covariance (`ActionSpace.prior_cov` of the prior width)."""
        return self._priors[action]

    def orbit_means(self) -> dict[tuple[str, str], float]:
        """Circular mean theta per (s, s') over ORBIT edges: the input of
        analyze.scores.model_error."""
        return {(k[0], k[2]): float(e.mu[0]) for k, e in self.edges.items() if k[1] == "ORBIT"}
