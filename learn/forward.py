"""A learned ATG as a forward model: p(s' | s, a, rho) from the out-edges of s (design §6).

Pure functions over plain edge records, shared by object identification (analyze/identify.py)
and anyone scoring a model by the likelihood of held-out transitions:

    p(s' | s, a, rho) = (1 - floor) * q(s') + floor / K,
    q(s') = sum_{edges s -a-> s'} n_e N(rho; mu_e, Sigma_e + s0^2 I) / (same over every s'),

where K is the number of outcomes considered (the aspect vocabulary) and `floor` the share of
probability kept for transitions the model has never seen, so no outcome is ever impossible (no
zeros, no NaN in a posterior). ORBIT's Gaussian is over the wrapped difference theta - mu. s0 is
a floor on the edge width (the execution noise): an edge seen once or with identical rhos would
otherwise claim a certainty the robot's actions cannot have. With no out-edge of s for a (or
every Gaussian negligibly small at rho), q is undefined and p is uniform: the model knows nothing.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from atglab.angles import wrap

DEFAULT_FLOOR = 0.02
# Per action type, the std (rad for ORBIT, m for GRASP) added to every edge's width.
DEFAULT_MIN_STD = {"ORBIT": 0.05, "GRASP": 0.01}


@dataclass(frozen=True)
class ModelEdge:
    """One learned edge s -a-> s': its count and the Gaussian of the rhos that produced it."""

    aspect_from: str
    action: str
    aspect_to: str
    n: int
    mu: tuple[float, ...]
    sigma: tuple[float, ...]  # row-major covariance (angular variance for ORBIT)


def log_gaussian(rho: np.ndarray, edge: ModelEdge, min_std: float) -> float:
    """log N(rho; mu, Sigma + min_std^2 I), the difference wrapped for ORBIT."""
    mu = np.asarray(edge.mu, float)
    d = mu.size
    if d == 0:  # RELEASE: no parameters, the count alone decides
        return 0.0
    diff = np.asarray(rho, float).reshape(-1) - mu
    if edge.action == "ORBIT":
        diff = wrap(diff)
    cov = np.asarray(edge.sigma, float).reshape(d, d) + (min_std**2) * np.eye(d)
    sign, logdet = np.linalg.slogdet(cov)
    if sign <= 0:
        return -math.inf
    maha = float(diff @ np.linalg.solve(cov, diff))
    return -0.5 * (maha + logdet + d * math.log(2 * math.pi))


def outcome_weights(
    edges: Iterable[ModelEdge], rho: Sequence[float], min_std: dict[str, float] | None = None
) -> dict[str, float]:
    """q(s') for the given out-edges of one (s, a): normalised, {} if nothing is known."""
    widths = DEFAULT_MIN_STD if min_std is None else min_std
    logs: dict[str, list[float]] = {}
    for edge in edges:
        if edge.n <= 0:
            continue
        value = math.log(edge.n) + log_gaussian(np.asarray(rho), edge, widths.get(edge.action, 0))
        logs.setdefault(edge.aspect_to, []).append(value)
    if not logs:
        return {}
    per_outcome = {s: float(np.logaddexp.reduce(v)) for s, v in logs.items()}
    top = max(per_outcome.values())
    if not math.isfinite(top) or top < -700:  # every Gaussian underflows: no information
        return {}
    weights = {s: math.exp(v - top) for s, v in per_outcome.items()}
    total = sum(weights.values())
    return {s: w / total for s, w in weights.items()}


def predict(
    edges: Iterable[ModelEdge],
    rho: Sequence[float],
    outcomes: Sequence[str],
    floor: float = DEFAULT_FLOOR,
    min_std: dict[str, float] | None = None,
) -> np.ndarray:
    """p(s' | s, a, rho) over `outcomes` (the vocabulary), from the out-edges of (s, a).

    Sums to one; every entry >= floor / len(outcomes) > 0. Learned outcomes missing from
    `outcomes` are dropped (their mass goes to the others when renormalised).
    """
    if not 0.0 < floor <= 1.0:
        raise ValueError(f"floor must be in (0, 1], got {floor!r}")
    k = len(outcomes)
    if k == 0:
        raise ValueError("predict needs at least one outcome")
    q = np.zeros(k)
    index = {s: i for i, s in enumerate(outcomes)}
    for s, w in outcome_weights(edges, rho, min_std).items():
        if s in index:
            q[index[s]] += w
    total = q.sum()
    if total <= 0:
        return np.full(k, 1.0 / k)
    return (1.0 - floor) * q / total + floor / k
