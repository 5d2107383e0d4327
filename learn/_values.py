"""Q-value iteration over f(s, a, s') (paper, Algorithm 1), one experience at a time.

    f(s, a, s') <- f + alpha * (r + gamma * max_{a', s''} f(s', a', s'') - f)

A new edge starts at f = 0. The max runs over the out-edges of s' only, so an update costs
O(out-degree(s')); nothing sweeps the graph. Algorithm 1 stops when every f(s, a, s') < epsilon:
a running count of edges at or above epsilon makes `converged()` O(1).
"""

from __future__ import annotations

from collections.abc import Iterable

from learn._atg import ATG, Edge, EdgeKey


class QTable:
    def __init__(self, atg: ATG, alpha: float, gamma: float, epsilon: float) -> None:
        self._atg = atg
        self.alpha = alpha
        self.gamma = gamma
        self.epsilon = epsilon
        self.f: dict[EdgeKey, float] = {}
        self._hot = 0  # edges with f >= epsilon

    def best(self, edges: Iterable[Edge]) -> tuple[Edge | None, float]:
        """The highest-valued edge among `edges` (first one on ties) and its value (0 if none)."""
        best_edge, best_f = None, 0.0
        for edge in edges:
            f = self.f.get(edge.key, 0.0)  # a self-loop's new edge is listed before its f
            if best_edge is None or f > best_f:
                best_edge, best_f = edge, f
        return best_edge, best_f

    def update(self, key: EdgeKey, reward: float) -> float:
        """Back up one experience on edge `key`; returns the updated f(s, a, s')."""
        old = self.f.get(key, 0.0)
        _, nxt = self.best(self._atg.out[key[2]])
        new = old + self.alpha * (reward + self.gamma * nxt - old)
        self._hot += (new >= self.epsilon) - (key in self.f and old >= self.epsilon)
        self.f[key] = new
        return new

    def converged(self) -> bool:
        """Every f(s, a, s') < epsilon (and at least one edge exists)."""
        return bool(self.f) and self._hot == 0
