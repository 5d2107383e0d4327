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

Two densities for an edge (`predictive`):

- "plugin": N(rho; mu, Sigma + s0^2 I), the fitted Gaussian taken as the truth.
- "student": the posterior predictive of a Gaussian whose mean and covariance are unknown, under
  a normal-inverse-Wishart prior with a flat mean and a weak covariance prior (nu0 = d + 2, so
  E[Sigma] = Psi0 = prior^2 I; `prior` per action type, e.g. the library's pooled edge width):
  a multivariate Student-t with n + 3 degrees of freedom, location mu and scale
  (Psi0 + (n - 1) Sigma) (n + 1) / (n (n + 3)), plus s0^2 I. An edge seen once or twice is a
  wide, heavy-tailed density, one seen 30 times nearly its fitted Gaussian: a sparse model no
  longer claims to know region boundaries it has sampled once (Murphy 2007, "Conjugate Bayesian
  analysis of the Gaussian distribution", eq. 258).

Two ways to weigh the outcomes by their counts (`counts`):

- "plugin": the counts n_e as they are (the outcome probabilities taken as n_e / N).
- "dirichlet": the outcome probabilities pi of (s, a) are unknown, with a symmetric Dirichlet
  prior of total concentration A over the K outcomes (alpha = A / K each), so that after the
  counts pi ~ Dir(n + alpha). An outcome never seen from (s, a) keeps alpha and the density of
  rho under no knowledge at all (uniform over the action's parameter range, `base_density`).
  The predictive is the exact posterior mean of the conditional,

      q(s') = E_pi[ pi_s' f_s'(rho) / sum_j pi_j f_j(rho) ],

  (f_s' the outcome's rho density: its edges' count-weighted mixture), a one-dimensional
  integral over Gamma variables (`dirichlet_shares`). With few counts it is flatter than the
  plug-in ratio and keeps a share A / (N + A) for the outcomes (s, a) has never shown; with many
  it tends to the plug-in ratio; with equal densities it is the Dirichlet mean (n + alpha) /
  (N + A). This is honest about a 500-action run's 1-5 samples per edge: an outcome ratio of
  3 : 1 from four tries is not a 75 % that repeated evidence may multiply.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from atglab.angles import wrap

DEFAULT_FLOOR = 0.02
# Per action type, the std (rad for ORBIT, m for GRASP) added to every edge's width.
DEFAULT_MIN_STD = {"ORBIT": 0.05, "GRASP": 0.01}
PREDICTIVES = ("plugin", "student")
COUNTS = ("plugin", "dirichlet")
DEFAULT_CONCENTRATION = 1.0  # A: one pseudo-observation in all, spread over the K outcomes
# The density of rho knowing nothing (the "dirichlet" counts' unseen outcomes): uniform over the
# action's range, ORBIT's full turn and the collector's default GRASP box (world.grasp_low/high,
# 0.20 x 0.10 x 0.28 m); RELEASE has no parameter (density 1, like its edges').
DEFAULT_BASE_DENSITY = {"ORBIT": 1.0 / (2 * math.pi), "GRASP": 1.0 / (0.20 * 0.10 * 0.28)}
# The log t grid of dirichlet_shares' integral: t = e^u, u in [-40, 60]. Wide enough that the
# integrand is < e^-30 of its peak outside for every count the library holds (checked against
# the closed form at N = 5000 in the tests), fine enough for peaks of width ~ 1 / sqrt(N).
_U = np.linspace(-40.0, 60.0, 10001)
_T = np.exp(_U)
_DU = _U[1] - _U[0]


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


def log_student(rho: np.ndarray, edge: ModelEdge, min_std: float, prior: Sequence[float]) -> float:
    """log of the edge's posterior predictive density at rho (multivariate Student-t, above).

    `prior` is the per-dimension std of the covariance prior (Psi0 = diag(prior^2)); an edge's
    stored sigma counts only from n >= 2 (at n = 1 it is the learner's placeholder width).
    """
    mu = np.asarray(edge.mu, float)
    d = mu.size
    if d == 0:
        return 0.0
    n = max(int(edge.n), 1)
    diff = np.asarray(rho, float).reshape(-1) - mu
    if edge.action == "ORBIT":
        diff = wrap(diff)
    psi = np.diag(np.asarray(prior, float).reshape(-1) ** 2 * np.ones(d))
    if n >= 2:
        psi = psi + (n - 1) * np.asarray(edge.sigma, float).reshape(d, d)
    dof = n + 3.0  # nu_n - d + 1 with nu_n = (d + 2) + n
    scale = psi * (n + 1) / (n * dof) + (min_std**2) * np.eye(d)
    sign, logdet = np.linalg.slogdet(scale)
    if sign <= 0:
        return -math.inf
    maha = float(diff @ np.linalg.solve(scale, diff))
    return (
        math.lgamma((dof + d) / 2)
        - math.lgamma(dof / 2)
        - 0.5 * d * math.log(dof * math.pi)
        - 0.5 * logdet
        - 0.5 * (dof + d) * math.log1p(maha / dof)
    )


def pooled_prior(edges: Iterable[ModelEdge], action: str, min_n: int = 3) -> tuple[float, ...]:
    """Per-dimension std for the covariance prior: the median fitted std of the edges of
    `action` seen at least `min_n` times (one shared guess of how wide a region is)."""
    stds = [
        np.sqrt(np.clip(np.diag(np.asarray(e.sigma, float).reshape(len(e.mu), len(e.mu))), 0, None))
        for e in edges
        if e.action == action and e.n >= min_n and len(e.mu) > 0
    ]
    if not stds:
        raise ValueError(f"no {action} edge with n >= {min_n} to pool a prior width from")
    return tuple(float(v) for v in np.median(np.stack(stds), axis=0))


def dirichlet_shares(
    conc: Sequence[float], log_w: Sequence[float], mult: Sequence[int] | None = None
) -> np.ndarray:
    """E[pi_a w_a / sum_j m_j pi_j w_j] for each group a, pi ~ Dir(conc) over the outcomes.

    Outcomes come in groups of m_j identical ones (concentration conc_j and density w_j =
    exp(log_w_j) each); the result is one outcome's share per group, so sum_j m_j out_j = 1.
    With pi = G / sum G, G_j ~ Gamma(conc_j) independent, and E[G e^-sG] = c (1 + s)^-(c+1),
    E[e^-sG] = (1 + s)^-c, the expectation is the integral over t >= 0 of
    w_a c_a (1 + t w_a)^-(c_a + 1) prod_j (1 + t w_j)^-(m_j c_j) (1 + t w_a)^(c_a),
    done in log t on a fixed grid (the ratio is scale-free, so w is taken relative to its top).
    A group whose density is below e^-60 of the top gets share 0 (the floor covers it).
    """
    c = np.asarray(conc, float)
    lw = np.asarray(log_w, float)
    m = np.ones(c.size) if mult is None else np.asarray(mult, float)
    if c.size == 0 or not (c.shape == lw.shape == m.shape):
        raise ValueError("dirichlet_shares needs equal, non-empty conc, log_w and mult")
    if np.any(c <= 0) or np.any(m < 1):
        raise ValueError("concentrations must be > 0 and multiplicities >= 1")
    out = np.zeros(c.size)
    finite = np.isfinite(lw)
    if not finite.any():
        raise ValueError("dirichlet_shares needs at least one finite log density")
    top = lw[finite].max()
    live = finite & (lw - top > -60.0)
    w = np.exp(lw[live] - top)
    cl, ml = c[live], m[live]
    # log (1 + t w_j) for every live group and grid point, and the log of the joint Laplace term.
    l1p = np.log1p(_T[None, :] * w[:, None])
    common = -(ml * cl) @ l1p
    log_g = np.log(w * cl)[:, None] - l1p + common[None, :] + _U[None, :]  # dt = t du
    out[live] = np.exp(log_g).sum(axis=1) * _DU
    return out


def _dirichlet_weights(
    logs: Mapping[str, list[tuple[float, float]]],
    outcomes: Sequence[str],
    concentration: float,
    log_base: float,
) -> dict[str, float]:
    """q(s') over `outcomes` (the prior's support) under the "dirichlet" counts, from
    per-outcome (log n_e, log f_e) of the seen ones."""
    outcomes = list(dict.fromkeys([*outcomes, *logs]))
    k = len(outcomes)
    alpha = concentration / k
    seen = [s for s in outcomes if s in logs]
    unseen = k - len(seen)
    conc, log_w, mult = [], [], []
    for s in seen:
        n = sum(math.exp(ln) for ln, _ in logs[s])
        conc.append(n + alpha)
        # The outcome's rho density: its edges' count-weighted mixture, sum n_e f_e / n.
        log_w.append(float(np.logaddexp.reduce([ln + lf for ln, lf in logs[s]])) - math.log(n))
        mult.append(1)
    if unseen:
        conc.append(alpha)
        log_w.append(log_base)
        mult.append(unseen)
    shares = dirichlet_shares(conc, log_w, mult)
    total = float(shares @ np.asarray(mult, float))
    out = {s: float(v) / total for s, v in zip(seen, shares, strict=False)}
    if unseen:
        rest = float(shares[-1]) / total
        for s in outcomes:
            out.setdefault(s, rest)
    return out


def _edge_logs(
    edges: Iterable[ModelEdge],
    rho: Sequence[float],
    widths: Mapping[str, float],
    predictive: str,
    prior: Mapping[str, Sequence[float]] | None,
) -> dict[str, list[tuple[float, float]]]:
    """Per outcome, (log n_e, log density of rho) of each edge into it."""
    logs: dict[str, list[tuple[float, float]]] = {}
    for edge in edges:
        if edge.n <= 0:
            continue
        s0 = widths.get(edge.action, 0)
        if predictive == "student" and edge.mu:
            if prior is None or edge.action not in prior:
                raise ValueError(f"the student predictive needs a prior width for {edge.action}")
            density = log_student(np.asarray(rho), edge, s0, prior[edge.action])
        else:
            density = log_gaussian(np.asarray(rho), edge, s0)
        logs.setdefault(edge.aspect_to, []).append((math.log(edge.n), density))
    return logs


def outcome_weights(
    edges: Iterable[ModelEdge],
    rho: Sequence[float],
    min_std: dict[str, float] | None = None,
    predictive: str = "plugin",
    prior: Mapping[str, Sequence[float]] | None = None,
) -> dict[str, float]:
    """q(s') for the given out-edges of one (s, a): normalised, {} if nothing is known."""
    widths = DEFAULT_MIN_STD if min_std is None else min_std
    if predictive not in PREDICTIVES:
        raise ValueError(f"predictive must be one of {', '.join(PREDICTIVES)}, got {predictive!r}")
    logs = {
        s: [ln + lf for ln, lf in v]
        for s, v in _edge_logs(edges, rho, widths, predictive, prior).items()
    }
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
    predictive: str = "plugin",
    prior: Mapping[str, Sequence[float]] | None = None,
    counts: str = "plugin",
    concentration: float = DEFAULT_CONCENTRATION,
    base_density: Mapping[str, float] | None = None,
    support: Sequence[str] | None = None,
) -> np.ndarray:
    """p(s' | s, a, rho) over `outcomes` (the vocabulary), from the out-edges of (s, a).

    Sums to one; every entry >= floor / len(outcomes) > 0. Learned outcomes missing from
    `outcomes` are dropped (their mass goes to the others when renormalised). `counts` =
    "dirichlet" weighs the outcomes by their Dirichlet posterior (module docstring) with total
    concentration `concentration` over `support` (default: all `outcomes`; e.g. the object's own
    aspects, the outcomes its (s, a) could show) and, for outcomes never seen, `base_density` of
    the action; outcomes outside the support get only the floor.
    """
    if not 0.0 < floor <= 1.0:
        raise ValueError(f"floor must be in (0, 1], got {floor!r}")
    k = len(outcomes)
    if k == 0:
        raise ValueError("predict needs at least one outcome")
    if counts not in COUNTS:
        raise ValueError(f"counts must be one of {', '.join(COUNTS)}, got {counts!r}")
    q = np.zeros(k)
    index = {s: i for i, s in enumerate(outcomes)}
    if counts == "dirichlet":
        if not concentration > 0.0:
            raise ValueError(f"concentration must be > 0, got {concentration!r}")
        if predictive not in PREDICTIVES:
            raise ValueError(
                f"predictive must be one of {', '.join(PREDICTIVES)}, got {predictive!r}"
            )
        widths = DEFAULT_MIN_STD if min_std is None else min_std
        edges = list(edges)
        logs = {
            s: v
            for s, v in _edge_logs(edges, rho, widths, predictive, prior).items()
            if s in index and any(math.isfinite(lf) for _, lf in v)
        }
        if not logs:  # nothing (usable) known of (s, a): the Dirichlet prior alone, uniform
            return np.full(k, 1.0 / k)
        densities = DEFAULT_BASE_DENSITY if base_density is None else base_density
        action = edges[0].action
        log_base = 0.0 if action not in densities else math.log(densities[action])
        within = outcomes if support is None else [s for s in support if s in index]
        weights = _dirichlet_weights(logs, within, concentration, log_base)
    else:
        weights = outcome_weights(edges, rho, min_std, predictive, prior)
    for s, w in weights.items():
        if s in index:
            q[index[s]] += w
    total = q.sum()
    if not total > 0:
        return np.full(k, 1.0 / k)
    return (1.0 - floor) * q / total + floor / k
