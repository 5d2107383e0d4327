"""Where the ground truth's grasp grid is refined: one bisection step at a time towards the
boundaries where grasp outcomes change (analyze.truth.grasp_grid.grasp_truth)."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass


def changed_midpoints(
    positions: list[float], outcomes: Sequence[object], min_gap: float
) -> list[float]:
    """Midpoints between neighbours (sorted positions) whose outcomes differ, where the gap
    between them is still wider than `min_gap`: one bisection step towards the boundary."""
    order = sorted(range(len(positions)), key=positions.__getitem__)
    out = []
    for i, j in zip(order, order[1:], strict=False):
        if outcomes[i] != outcomes[j] and positions[j] - positions[i] > min_gap + 1e-12:
            out.append((positions[i] + positions[j]) / 2)
    return out


def rho_refinements(held: dict[tuple, object], resolution: tuple[float, ...]) -> list[tuple]:
    """New rho points, one bisection step: for every pair of executed points that differ only
    along one axis, with no executed point between them, whose outcomes (`held`: rho -> outcome)
    differ and whose gap is wider than that axis's resolution, their midpoint."""
    new: set[tuple] = set()
    for axis, res in enumerate(resolution):
        lines: dict[tuple, list[tuple]] = defaultdict(list)
        for rho in held:
            lines[rho[:axis] + rho[axis + 1 :]].append(rho)
        for points in lines.values():
            coords = [p[axis] for p in points]
            for mid in changed_midpoints(coords, [held[p] for p in points], res):
                base = points[0]
                new.add(base[:axis] + (round(mid, 6),) + base[axis + 1 :])
    return sorted(p for p in new if p not in held)


@dataclass(frozen=True)
class Refinement:
    """Where the grasp grid is refined: outcomes change within a few degrees of start angle and a
    centimetre of rho (docs/world.md, *What decides a grasp*), far finer than the regular grid.

    Start angles: between two neighbouring starts of one aspect whose outcomes over the regular
    rho grid differ, a start half-way, until neighbours are at most `start_deg` apart. Rho: at
    every start, between two neighbouring executed points along one axis whose outcomes differ, the
    midpoint, until they are at most `rho` (x, y, z, m) apart. Off when `start_deg` is 0.
    """

    start_deg: float = 0.0
    rho: tuple[float, float, float] = (0.0125, 0.0125, 0.01)


NO_REFINEMENT = Refinement()  # the regular grasp grid only
