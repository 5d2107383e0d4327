"""Intrinsic reward functions, chosen by name so that several compare on one experience log.

Every reward is in [0, 1] and exactly 1.0 for a new edge or a new node (paper, Affordance Modeling:
"the differential variance between an arbitrarily wide Gaussian and an arbitrarily thin Gaussian",
bounded by 1.0). They differ on a known edge:

- `diffvar` (the paper's): |‖Sigma_k‖_2 - ‖Sigma_{k-1}‖_2|, spectral norm, capped at 1.0.
- `novelty`: 1 / n, n the edge's count after this experience (count-based). 1 / n rather than the
  usual 1 / sqrt(n) so that the reward is consumable within Algorithm 1's stop rule: with
  epsilon = 0.01, 1 / sqrt(n) would need 10^4 visits per edge.
- `infogain`: the change in differential entropy of the edge's Gaussian,
  |dH| = 0.5 |log det S_k - log det S_{k-1}|, squashed by 1 - exp(-|dH|). S = Sigma + 1e-3 Sigma_0
  (Sigma_0 the action's prior width) so that rank-deficient covariances (2 GRASP points in 3-D)
  keep a finite entropy.
- `meanvar`: the change in the variance of the edge's *mean*, |‖Sigma_k‖_2 / k -
  ‖Sigma_{k-1}‖_2 / (k - 1)| / max(‖Sigma_0‖_2, ‖Sigma_k‖_2), relative to the prior width
  Sigma_0 or, for an edge wider than that (a failed GRASP spans the box), to its own spread: so
  unit-free. Capped at 1.0. The paper's differential variance rewards a better estimate of an
  edge's *spread*; this one rewards a better estimate of its *mean*, which is what the model
  error scores, and it is consumed (below epsilon = 0.01) after ~6 samples of an ORBIT edge
  instead of ~20, ~11 of a wide one (docs/learner.md). RELEASE edges (no parameters) get 1 / n.

Sigma is in the action's native units (radians^2 for ORBIT, m^2 for GRASP), as in the paper; so
`diffvar` gives GRASP edges far smaller rewards than ORBIT edges, while `novelty` and `infogain`
are unit-free. Edges without parameters (RELEASE) have Sigma = 0x0: `diffvar` and `infogain` give 0
after the first visit, `novelty` still decays as 1 / n.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from learn._atg import Observed

RewardFn = Callable[[Observed], float]

_ENTROPY_FLOOR = 1e-3  # fraction of the prior covariance added before taking log det


def _spectral_norm(sigma: np.ndarray) -> float:
    if sigma.size == 0:
        return 0.0
    if sigma.shape == (1, 1):
        return abs(float(sigma[0, 0]))  # skip the SVD on ORBIT's hot path
    return float(np.linalg.norm(sigma, 2))


def _log_det(sigma: np.ndarray, prior: np.ndarray) -> float:
    if sigma.size == 0:
        return 0.0
    if sigma.shape == (1, 1):
        return math.log(float(sigma[0, 0]) + _ENTROPY_FLOOR * float(prior[0, 0]))
    return float(np.linalg.slogdet(sigma + _ENTROPY_FLOOR * prior)[1])


def diffvar(obs: Observed) -> float:
    if obs.new_edge or obs.new_node:
        return 1.0
    return min(1.0, abs(_spectral_norm(obs.sigma_after) - _spectral_norm(obs.sigma_before)))


def novelty(obs: Observed) -> float:
    if obs.new_edge or obs.new_node:
        return 1.0
    return 1.0 / obs.edge.n


def infogain(obs: Observed) -> float:
    if obs.new_edge or obs.new_node:
        return 1.0
    after, before = _log_det(obs.sigma_after, obs.prior), _log_det(obs.sigma_before, obs.prior)
    d_entropy = 0.5 * abs(after - before)
    return 1.0 - math.exp(-d_entropy)


def meanvar(obs: Observed) -> float:
    n = obs.edge.n
    if obs.new_edge or obs.new_node or n < 2:
        return 1.0
    prior = _spectral_norm(obs.prior)
    if prior == 0.0:  # no parameters: nothing to estimate but the count
        return 1.0 / n
    after = _spectral_norm(obs.sigma_after)
    before = _spectral_norm(obs.sigma_before)
    scale = max(prior, after)  # an edge wider than the prior is judged on its own spread
    return min(1.0, abs(after / n - before / (n - 1)) / scale)


# Append only: a reward's position here is its part index in replay output (docs/learner.md).
REWARDS: dict[str, RewardFn] = {
    "diffvar": diffvar,
    "novelty": novelty,
    "infogain": infogain,
    "meanvar": meanvar,
}


def get_reward(name: str) -> RewardFn:
    try:
        return REWARDS[name]
    except KeyError:
        raise ValueError(f"unknown reward {name!r}; known: {', '.join(REWARDS)}") from None
