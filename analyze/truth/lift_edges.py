"""The lift ground truth's edges and their probability mass (analyze.truth.lift_truth).

The mass of a transition (s, a, s') is its probability under the pose distribution of its
resting face and action (docs/results.md, *Ground truth with LIFT and PLACE*): ORBIT from a
uniform view with theta ~ U[-pi, pi); GRASP from a uniform view with rho uniform in the grasp
box; RELEASE and LIFT from those grasps that held; PLACE from those lifts that held, psi ~
U[-pi, pi]. Each face's masses of one action sum to 1. How often a view's grasps hold comes from
the view-angle model (analyze.truth.grasp_model.hold_probability): the chains' grid is too coarse
for a hold window a few degrees wide; the view's held chains share its hold mass equally. What
follows a hold from a single-face view (RELEASE, LIFT, PLACE) comes from the lift map's rows
turned to that view (analyze.truth.lift_map), finer than the chains' rho grid, where the truth
has them.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from analyze.truth.aspect_map import AspectMap, orbit_truth
from analyze.truth.resting import PsiPoint

Key = tuple[str, str, str]  # (aspect_from, action, aspect_to)


def edge_row(s: str, action: str, s2: str, samples: list[np.ndarray]) -> dict:
    """An edge row (GT_EDGES): n, and mu and Sigma over its parameter samples."""
    array = np.array(samples)
    mu = array.mean(axis=0) if array.size else np.empty(0)
    cov = (
        np.cov(array.T, ddof=0).reshape(-1)
        if array.size and len(array) > 1
        else np.zeros(mu.size**2)
    )
    return {
        "aspect_from": s,
        "action": action,
        "aspect_to": s2,
        "n": len(samples),
        "mu": np.atleast_1d(mu).tolist(),
        "sigma": np.asarray(cov).reshape(-1).tolist(),
    }


def orbit_edges(amap: AspectMap) -> tuple[list[dict], dict[Key, float]]:
    """One face's ORBIT edges (the upright truth's rows) and their mass: the share of the dense
    (start, theta) grid that makes them."""
    rows, mass = [], {}
    cells = len(amap.aspects) ** 2
    for (s, s2), (mu, n, std) in orbit_truth(amap).items():
        rows.append(
            {
                "aspect_from": s,
                "action": "ORBIT",
                "aspect_to": s2,
                "n": n,
                "mu": [mu],
                "sigma": [std * std],
            }
        )
        mass[(s, "ORBIT", s2)] = n / cells
    return rows, mass


def reweighted(rows: list[dict], hold: dict[str, float]) -> list[dict]:
    """The rows with each view's weight split by `hold` (view -> hold probability) between its
    held and its failed chains; a view with only one kind keeps its weight on it."""
    total: dict[str, float] = defaultdict(float)
    count: dict[tuple[str, bool], int] = defaultdict(int)
    for r in rows:
        total[r["aspect_from"]] += r["weight"]
        count[(r["aspect_from"], bool(r["aspect_released"]))] += 1
    out = []
    for r in rows:
        view, held = r["aspect_from"], bool(r["aspect_released"])
        if count[(view, not held)] == 0:
            share = 1.0
        else:
            p = hold.get(view, 0.0)
            share = p if held else 1.0 - p
        out.append(dict(r, weight=total[view] * share / count[(view, held)]))
    return out


def chain_samples(
    rows: list[dict], psis: list[PsiPoint], outcomes: list[dict] | None = None
) -> tuple[dict[Key, list[np.ndarray]], dict[Key, float], set[str], set[str]]:
    """One face's GRASP transitions from its chains `rows`, and RELEASE, LIFT and PLACE from
    the held ones of `outcomes` (default `rows`; the lift map's where a view has them): each
    one's parameter samples and mass, and the grasp and lifted aspects reached (a grasp or
    lifted aspect may look the same on two faces: merge_edges pools their samples)."""
    samples: dict[Key, list[np.ndarray]] = defaultdict(list)
    weights: dict[Key, float] = defaultdict(float)
    totals: dict[str, float] = defaultdict(float)
    grasp_aspects: set[str] = set()
    lifted_aspects: set[str] = set()
    share = {p.psi: p.mass for p in psis}

    def add(key: Key, sample: np.ndarray, weight: float) -> None:
        samples[key].append(sample)
        weights[key] += weight
        totals[key[1]] += weight

    for r in rows:
        add((r["aspect_from"], "GRASP", r["aspect_to"]), np.array(r["rho"]), r["weight"])
        if r["aspect_released"]:
            grasp_aspects.add(r["aspect_to"])
    for r in rows if outcomes is None else outcomes:
        w = r["weight"]
        if not r["aspect_released"]:
            continue
        add((r["aspect_to"], "RELEASE", r["aspect_released"]), np.empty(0), w)
        add((r["aspect_to"], "LIFT", r["aspect_lifted"]), np.empty(0), w)
        if r["lifted"]:
            lifted_aspects.add(r["aspect_lifted"])
        for p in r["places"]:
            add(
                (r["aspect_lifted"], "PLACE", p["aspect"]),
                np.array([p["psi"]]),
                w * share[p["psi"]],
            )
    mass = {
        key: weights[key] / totals[key[1]] if totals[key[1]] else 0.0 for key in sorted(samples)
    }
    return dict(samples), mass, grasp_aspects, lifted_aspects


def merge_edges(per_face: list[dict[Key, list[np.ndarray]]]) -> list[dict]:
    """Edge rows over every face's samples, a transition seen on two faces pooled."""
    pooled: dict[Key, list[np.ndarray]] = defaultdict(list)
    for samples in per_face:
        for key, values in samples.items():
            pooled[key].extend(values)
    return [edge_row(*key, pooled[key]) for key in sorted(pooled)]
