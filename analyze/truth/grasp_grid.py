"""The ground truth's GRASP edges: GRASP over a grid of rho from start poses spread over each
aspect's region, executed for real (and RELEASE after a valid grasp), refined where the outcome
changes (analyze.truth.ground_truth).
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
from tqdm import tqdm

from analyze.truth.aspect_map import AspectMap, regions
from analyze.truth.lift_edges import edge_row
from analyze.truth.observer import Observer
from analyze.truth.refinement import NO_REFINEMENT, Refinement, changed_midpoints, rho_refinements
from atglab.angles import wrap_scalar
from atglab.objects import DEFAULT_OBJECT
from collect.config import WorldConfig


def grasp_truth(
    amap: AspectMap,
    seed: int,
    grid: tuple[int, int, int],
    starts_per_aspect: int,
    progress: bool,
    obj: str = DEFAULT_OBJECT,
    refine: Refinement = NO_REFINEMENT,
) -> tuple[list[dict], set[str], list[dict]]:
    """Execute GRASP over a rho grid from start poses in every aspect region (and RELEASE),
    refined where the outcome changes (`refine`).

    Returns the edge rows, the grasp aspects and the raw outcome of every executed grasp (start
    angle, rho, outcome, release outcome, and whether it belongs to the regular grid or to a
    refinement: the offline world, analyze.truth.offline_world, replays all of them). The edges' mu
    and Sigma come from the regular grid (a uniform design), refinements only add transitions the
    grid did not see.
    """
    rhos = rho_grid(grid)
    # The regular grid's size; refinements add to the total as they are found.
    grasps = _Grasps(seed, obj, progress, len(rhos) * starts_per_aspect * len(regions(amap)))
    starts, by_start = _regular_design(grasps, amap, rhos, starts_per_aspect)
    if refine.start_deg > 0:
        _refine_starts(grasps, starts, by_start, rhos, refine.start_deg)
        _refine_rhos(grasps, by_start, refine.rho)
    grasps.close()
    return (*_grasp_edges(grasps.outcomes), grasps.outcomes)


def rho_grid(grid: tuple[int, int, int]) -> list[tuple[float, float, float]]:
    """The regular rho grid: `grid` points per axis x, y, z over the world's grasp box."""
    box = WorldConfig()
    axes = [
        np.linspace(lo, hi, k)
        for lo, hi, k in zip(box.grasp_low, box.grasp_high, grid, strict=True)
    ]
    return [(float(x), float(y), float(z)) for x in axes[0] for y in axes[1] for z in axes[2]]


class _Grasps:
    """Grasps executed on one noise-free world, each from exactly the pose its start angle
    reached (the world state is restored), with every outcome row in the order executed."""

    def __init__(self, seed: int, obj: str, progress: bool, total: int) -> None:
        self.observer = Observer(seed, obj)
        self.observer.execute("ORBIT", (0.0,))
        self.outcomes: list[dict] = []
        self.bar = tqdm(total=total, desc="grasp grid", disable=not progress, unit="grasp")
        self.poses: dict[float, tuple[dict, float]] = {}  # start -> (world state, reached angle)

    def from_start(self, phi: float, points: list[tuple], refined: bool) -> list[dict]:
        """Orbit to phi, then execute each rho from exactly that pose (state restored)."""
        observer = self.observer
        observer.execute("ORBIT", (wrap_scalar(phi - observer.phi()),))
        observer.start()
        start_phi = observer.phi()  # where the orbit actually ended, not where it aimed
        self.poses[phi] = (observer.world.get_state(), start_phi)
        return [self.grasp(phi, rho, refined) for rho in points]

    def grasp(self, phi: float, rho: tuple, refined: bool) -> dict:
        """GRASP with `rho` from the pose of start `phi` (and RELEASE if it held): its row."""
        observer = self.observer
        start_state, start_phi = self.poses[phi]
        observer.world.set_state(start_state)
        observer.start()
        s = observer.aspect
        s2 = observer.act("GRASP", rho).aspect
        released = ""
        if observer.world.grasping:
            released = observer.act("RELEASE", ()).aspect
        self.bar.update(1)
        row = {
            "phi_deg": round(math.degrees(start_phi), 6),
            "aspect_from": s,
            "rho": [float(v) for v in rho],
            "aspect_to": s2,
            "aspect_released": released,
        }
        if refined:
            row["refined"] = True
        self.outcomes.append(row)
        return row

    def close(self) -> None:
        self.bar.close()
        self.observer.close()


def _regular_design(
    grasps: _Grasps, amap: AspectMap, rhos: list[tuple], starts_per_aspect: int
) -> tuple[dict[str, list[float]], dict[float, list[dict]]]:
    """Every rho from starts at each region's centre and +/- a third of its width: the start
    angles of each aspect (rad, unwrapped about its centre) and the outcome rows of each start."""
    starts: dict[str, list[float]] = {}
    by_start: dict[float, list[dict]] = {}
    for aspect, (width, centre) in regions(amap).items():
        offsets = (
            np.linspace(-width / 3, width / 3, starts_per_aspect)
            if starts_per_aspect > 1
            else np.zeros(1)
        )
        starts[aspect] = [math.radians(centre + o) for o in offsets]
        for phi in starts[aspect]:
            by_start[phi] = grasps.from_start(phi, rhos, False)
    return starts, by_start


def _outcome(row: dict) -> object:
    """What a grasp came to: held (True), or the aspect it ended in."""
    return bool(row["aspect_released"]) or row["aspect_to"]


def _refine_starts(
    grasps: _Grasps,
    starts: dict[str, list[float]],
    by_start: dict[float, list[dict]],
    rhos: list[tuple],
    start_deg: float,
) -> None:
    """Start angles: bisect between neighbouring starts of an aspect whose outcomes over the
    regular rho grid differ, until they are at most `start_deg` apart."""

    def signature(rows: list[dict]) -> tuple:
        return tuple(_outcome(r) for r in rows[: len(rhos)])

    changed = True
    while changed:
        changed = False
        for phis in starts.values():
            new = changed_midpoints(
                phis, [signature(by_start[p]) for p in phis], math.radians(start_deg)
            )
            grasps.bar.total += len(new) * len(rhos)
            for phi in new:
                by_start[phi] = grasps.from_start(phi, rhos, True)
                phis.append(phi)
                changed = True


def _refine_rhos(
    grasps: _Grasps, by_start: dict[float, list[dict]], resolution: tuple[float, ...]
) -> None:
    """Rho: at every start, bisect between neighbouring points whose outcomes differ."""
    for phi in sorted(by_start):
        while True:
            held = {tuple(r["rho"]): _outcome(r) for r in by_start[phi]}
            new_points = rho_refinements(held, resolution)
            if not new_points:
                break
            grasps.bar.total += len(new_points)
            for rho in new_points:  # from the very pose of this start's grid grasps
                by_start[phi].append(grasps.grasp(phi, rho, True))


def _grasp_edges(outcomes: list[dict]) -> tuple[list[dict], set[str]]:
    """The GRASP and RELEASE edges of the executed grasps: every transition any of them showed;
    mu and Sigma over the regular grid's samples (the refinements crowd boundaries), over the
    refinements' only for a transition the grid never showed."""
    stats: dict[tuple[str, str, str], dict[bool, list[np.ndarray]]] = defaultdict(
        lambda: defaultdict(list)
    )
    grasp_aspects: set[str] = set()
    for r in outcomes:
        refined = bool(r.get("refined"))
        stats[(r["aspect_from"], "GRASP", r["aspect_to"])][refined].append(np.array(r["rho"]))
        if r["aspect_released"]:
            grasp_aspects.add(r["aspect_to"])
            stats[(r["aspect_to"], "RELEASE", r["aspect_released"])][refined].append(np.empty(0))
    rows = []
    for (s, action, s2), split in sorted(stats.items()):
        rows.append(edge_row(s, action, s2, split[False] or split[True]))
    return rows, grasp_aspects
