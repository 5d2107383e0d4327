"""Travel values: what acting from each aspect is worth through the whole learned graph.

With LIFT and PLACE the informative transitions lie several actions away (a new face's ORBITs
wait behind a GRASP that held, a LIFT and a PLACE that turned the face up), so the `plan` rule
values an outcome aspect by discounted value iteration over the learned ATG instead of its
best edge alone (docs/learner.md, *Lift and place*):

    Q(s, a) = (sum_e n_e (f_e + GAMMA V(s'_e) [s'_e != s]) + U V_MAX) / (sum_e n_e + U)
    V(s)    = max over the types available at s of Q(s, a)

over the out-edges e of s under a (n_e experiences, value f_e, outcome s'_e), U the unknown
outcome's pseudo-count (the `plan` rule's UNKNOWN_COUNT). Optimistic as R-max is: an outcome not
seen yet, a type never tried at s and an aspect never acted from are worth V_MAX = 1 / (1 -
GAMMA), every f being at most 1. A self-loop travels nowhere, so it adds only its f. Pure numpy
over the edge list; the same graph gives the same values.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from learn._actions import available_actions, is_grasping, is_lifted
from learn._atg import ATG, EdgeKey

GAMMA = 0.9  # discount per action along a path of the learned graph
V_MAX = 1.0 / (1.0 - GAMMA)  # every f <= 1: no path is worth more
TOLERANCE = 1e-9  # the iteration stops once no value moves by more than this
MAX_SWEEPS = 2000  # GAMMA^2000 is far below TOLERANCE: the cap is never what stops it


def travel_values(
    atg: ATG, f: Mapping[EdgeKey, float], actions: Sequence[str], unknown_count: float
) -> dict[str, float]:
    """V(s) for every aspect of `atg` under the action set `actions` (see the module text)."""
    names = list(atg.nodes)
    index = {s: i for i, s in enumerate(names)}
    # One row per (aspect, available type): the types offered there (available_actions).
    rows: dict[tuple[str, str], int] = {}
    row_node: list[int] = []
    for s in names:
        for action in available_actions(tuple(actions), is_grasping(s), is_lifted(s)):
            rows[(s, action)] = len(row_node)
            row_node.append(index[s])
    src, tgt, counts, values, loops = [], [], [], [], []
    for key, edge in atg.edges.items():
        row = rows.get((key[0], key[1]))
        if row is None:  # an action outside this set (a log replayed with fewer types)
            continue
        src.append(row)
        tgt.append(index[key[2]])
        counts.append(float(edge.n))
        values.append(f.get(key, 0.0))
        loops.append(key[0] == key[2])
    n_rows = len(row_node)
    row_of = np.array(src, dtype=np.intp)
    target = np.array(tgt, dtype=np.intp)
    n = np.array(counts)
    travels = ~np.array(loops, dtype=bool)
    total = np.bincount(row_of, weights=n, minlength=n_rows).astype(float)  # int when empty
    tried = total > 0
    known = np.bincount(row_of, weights=n * np.array(values), minlength=n_rows).astype(float)
    known += unknown_count * V_MAX
    denominator = total + unknown_count
    acted = np.array([bool(atg.out[s]) for s in names], dtype=bool)
    node_of = np.array(row_node, dtype=np.intp)
    v = np.full(len(names), V_MAX)
    for _ in range(MAX_SWEEPS):
        travel = np.bincount(row_of, weights=n * travels * GAMMA * v[target], minlength=n_rows)
        travel = travel.astype(float)
        q = np.where(tried, (known + travel) / denominator, V_MAX)
        best = np.full(len(names), -np.inf)
        np.maximum.at(best, node_of, q)
        new = np.where(acted & np.isfinite(best), best, V_MAX)
        if np.max(np.abs(new - v), initial=0.0) <= TOLERANCE:
            v = new
            break
        v = new
    return {s: float(v[i]) for i, s in enumerate(names)}
