"""The empirical ground-truth ATG (paper, Results; design §5).

ORBIT: the robot (noise off) circles the cube in small steps, perceiving the aspect at every
viewing angle phi through the collector's own perception; this gives the aspect regions around
the cube. Because ORBIT(theta) from phi ends at phi + theta, the outcome of every (start, theta)
pair on a dense grid follows from the map: the true edge (s, s') is the circular mean of theta over
all starts in region s and all theta that land in region s'. A seeded sample of (start, theta)
pairs is also executed for real, and the agreement of executed outcomes with the map is reported.

GRASP (with --actions orbit,grasp): from start poses spread over each aspect's region, GRASP over
a grid of rho is executed for real; the outcome aspect gives (s, GRASP, s') with the mean rho, and
after a valid grasp RELEASE gives (s | grasp, RELEASE, s'').
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from tqdm import tqdm

from atglab.angles import circular_difference, circular_mean, wrap_scalar
from atglab.errors import AtgError, one_line
from atglab.objects import DEFAULT_OBJECT, get_object
from atglab.parts import TableError, read_table, write_bytes_atomic, write_part
from atglab.schemas import EDGE_FIELDS
from atglab.seeding import Stream, make_rng
from collect import WorldDriver
from collect.config import NoiseConfig, WorldConfig
from collect.settings import parse_actions
from collect.world import World

DEFAULT_DIR = Path("data/ground_truth")

GT_NODES = pa.schema(
    [
        ("aspect", pa.string()),
        ("kind", pa.string()),
        ("width_deg", pa.float64()),
        ("centre_deg", pa.float64()),
    ]
)
GT_EDGES = pa.schema(EDGE_FIELDS)


def truth_dir(obj: str = DEFAULT_OBJECT, root: Path = DEFAULT_DIR) -> Path:
    """Where an object's ground truth lives by default: the ARcube's where it always was."""
    return Path(root) if obj == DEFAULT_OBJECT else Path(root) / obj


class TruthError(AtgError, ValueError):
    """Ground truth is missing, incomplete, or was built for another action set."""


@dataclass(frozen=True)
class Truth:
    aspects: list[str]
    orbit: dict[tuple[str, str], float]  # (s, s') -> true circular mean theta
    edges: pa.Table  # every true edge (GT_EDGES)
    actions: tuple[str, ...]


@dataclass(frozen=True)
class AspectMap:
    """The aspect seen from each viewing angle (polar angle of the base about the cube)."""

    phi: np.ndarray  # (N,) rad, evenly spaced, phi[0] the first view
    aspects: list[str]  # (N,)

    @property
    def step(self) -> float:
        return 2.0 * math.pi / len(self.phi)


# --------------------------------------------------------------------------- the pure part
def orbit_truth(amap: AspectMap) -> dict[tuple[str, str], tuple[float, int, float]]:
    """(s, s') -> (circular mean theta, count, circular std) over the dense (start, theta) grid."""
    n = len(amap.aspects)
    thetas = np.array([wrap_scalar(j * amap.step) for j in range(n)])
    sums: dict[tuple[str, str], complex] = defaultdict(complex)
    counts: dict[tuple[str, str], int] = defaultdict(int)
    for i, s in enumerate(amap.aspects):
        for j in range(n):
            key = (s, amap.aspects[(i + j) % n])
            sums[key] += complex(math.cos(thetas[j]), math.sin(thetas[j]))
            counts[key] += 1
    out = {}
    for key in sorted(sums):
        resultant = abs(sums[key]) / counts[key]
        std = math.sqrt(-2.0 * math.log(max(resultant, 1e-12)))
        out[key] = (math.atan2(sums[key].imag, sums[key].real), counts[key], std)
    return out


def regions(amap: AspectMap) -> dict[str, tuple[float, float]]:
    """Aspect -> (angular width in degrees, circular centre in degrees) of its region."""
    out = {}
    for aspect in dict.fromkeys(amap.aspects):
        phis = amap.phi[[a == aspect for a in amap.aspects]]
        out[aspect] = (math.degrees(len(phis) * amap.step), math.degrees(circular_mean(phis)))
    return out


# ------------------------------------------------------------------------ the simulated part
class _Observer(WorldDriver):
    """The collector's world driver on a noise-free world, with the base's viewing angle."""

    def __init__(
        self, seed: int, obj: str = DEFAULT_OBJECT, config: WorldConfig | None = None
    ) -> None:
        # Noise off unless a config says otherwise (the offline world's agreement uses a trial's).
        super().__init__(
            World(config or WorldConfig(noise=NoiseConfig(enabled=False), object=obj), seed=seed)
        )
        self.start()

    def start(self) -> None:
        """Fresh perception (as at a trial's start), the world where it is, and a first look;
        until a tag is seen, actions aim at the true centre, read from an observation first."""
        self.restart(self.world.observe().object_pos)
        self.look()

    def phi(self) -> float:
        """The base's polar angle about the true cube centre (evaluation, not control)."""
        base, cube = self.world.base_pose(), self.world.object_position()
        return math.atan2(base[1] - cube[1], base[0] - cube[0])


def aspect_map(seed: int, step_deg: float, progress: bool, obj: str = DEFAULT_OBJECT) -> AspectMap:
    """Orbit a full turn in small steps, then put each grid angle's nearest view on the grid.

    The views land a little off the commanded angles (the orbit converges within a tolerance and
    circles the perceived centre), so they are matched to the grid by their measured angle.
    """
    observer = _Observer(seed, obj)
    observer.act("ORBIT", (0.0,))  # onto the circle, facing the cube
    phis, aspects = [], []
    start = observer.phi()
    travelled = 0.0
    bar = tqdm(total=360, desc="aspect map", disable=not progress, unit="deg")
    while travelled < 2 * math.pi + math.radians(step_deg):
        phi = observer.phi()
        phis.append(phi)
        aspects.append(observer.aspect)
        observer.act("ORBIT", (math.radians(step_deg),))
        moved = wrap_scalar(observer.phi() - phi)
        travelled += moved
        bar.update(math.degrees(moved))
    bar.close()
    observer.close()
    n = int(round(360.0 / step_deg))
    grid = np.array([wrap_scalar(start + k * 2 * math.pi / n) for k in range(n)])
    seen = np.array(phis)
    nearest = [int(np.argmin(np.abs(circular_difference(seen, g)))) for g in grid]
    return AspectMap(grid, [aspects[i] for i in nearest])


def validate_orbits(
    amap: AspectMap, seed: int, samples: int, progress: bool, obj: str = DEFAULT_OBJECT
) -> float:
    """Execute seeded (start, theta) pairs for real; the fraction whose outcome the map predicts."""
    observer = _Observer(seed, obj)
    rng = make_rng(seed, Stream.GROUND_TRUTH)
    observer.execute("ORBIT", (0.0,))
    agree = 0
    for _ in tqdm(range(samples), desc="validate", disable=not progress, unit="orbit"):
        theta = float(rng.uniform(-math.pi, math.pi))
        phi = observer.phi() + theta
        seen = observer.act("ORBIT", (theta,)).aspect
        index = int(round(wrap_scalar(phi - amap.phi[0]) / amap.step)) % len(amap.aspects)
        agree += seen == amap.aspects[index]
    observer.close()
    return agree / samples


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


def grasp_truth(
    amap: AspectMap,
    seed: int,
    grid: tuple[int, int, int],
    starts_per_aspect: int,
    progress: bool,
    obj: str = DEFAULT_OBJECT,
    refine: Refinement = Refinement(),
) -> tuple[list[dict], set[str], list[dict]]:
    """Execute GRASP over a rho grid from start poses in every aspect region (and RELEASE),
    refined where the outcome changes (`refine`).

    Returns the edge rows, the grasp aspects and the raw outcome of every executed grasp (start
    angle, rho, outcome, release outcome, and whether it belongs to the regular grid or to a
    refinement: the offline world, analyze.truth.offline_world, replays all of them). The edges' mu
    and Sigma come from the regular grid (a uniform design), refinements only add transitions the
    grid did not see.
    """
    box = WorldConfig()
    axes = [
        np.linspace(lo, hi, k)
        for lo, hi, k in zip(box.grasp_low, box.grasp_high, grid, strict=True)
    ]
    rhos = [(float(x), float(y), float(z)) for x in axes[0] for y in axes[1] for z in axes[2]]
    observer = _Observer(seed, obj)
    observer.execute("ORBIT", (0.0,))
    outcomes: list[dict] = []
    bar = tqdm(desc="grasp grid", disable=not progress, unit="grasp")

    poses: dict[float, tuple[dict, float]] = {}  # start -> (world state, reached angle)

    def run_start(phi: float, points: list[tuple], refined: bool) -> list[dict]:
        """Orbit to phi, then execute each rho from exactly that pose (state restored)."""
        observer.execute("ORBIT", (wrap_scalar(phi - observer.phi()),))
        observer.start()
        start_phi = observer.phi()  # where the orbit actually ended, not where it aimed
        poses[phi] = (observer.world.get_state(), start_phi)
        return [grasp_once(*poses[phi], rho, refined) for rho in points]

    def grasp_once(start_state: dict, start_phi: float, rho: tuple, refined: bool) -> dict:
        observer.world.set_state(start_state)
        observer.start()
        s = observer.aspect
        s2 = observer.act("GRASP", rho).aspect
        released = ""
        if observer.world.grasping:
            released = observer.act("RELEASE", ()).aspect
        bar.update(1)
        row = {
            "phi_deg": round(math.degrees(start_phi), 6),
            "aspect_from": s,
            "rho": [float(v) for v in rho],
            "aspect_to": s2,
            "aspect_released": released,
        }
        if refined:
            row["refined"] = True
        outcomes.append(row)
        return row

    # The regular design: starts at each region's centre and +/- a third of its width.
    starts: dict[str, list[float]] = {}  # aspect -> start angles (rad, unwrapped about centre)
    by_start: dict[float, list[dict]] = {}
    for aspect, (width, centre) in regions(amap).items():
        offsets = (
            np.linspace(-width / 3, width / 3, starts_per_aspect)
            if starts_per_aspect > 1
            else np.zeros(1)
        )
        starts[aspect] = [math.radians(centre + o) for o in offsets]
        for phi in starts[aspect]:
            by_start[phi] = run_start(phi, rhos, False)
    if refine.start_deg > 0:
        # Start angles: bisect between neighbouring starts of an aspect whose outcomes differ.
        def signature(rows: list[dict]) -> tuple:
            return tuple(bool(r["aspect_released"]) or r["aspect_to"] for r in rows[: len(rhos)])

        changed = True
        while changed:
            changed = False
            for phis in starts.values():
                new = changed_midpoints(
                    phis,
                    [signature(by_start[p]) for p in phis],
                    math.radians(refine.start_deg),
                )
                for phi in new:
                    by_start[phi] = run_start(phi, rhos, True)
                    phis.append(phi)
                    changed = True
        # Rho: at every start, bisect between neighbouring points whose outcomes differ.
        for phi in sorted(by_start):
            while True:
                held = {
                    tuple(r["rho"]): (bool(r["aspect_released"]) or r["aspect_to"])
                    for r in by_start[phi]
                }
                new_points = rho_refinements(held, refine.rho)
                if not new_points:
                    break
                for rho in new_points:  # from the very pose of this start's grid grasps
                    by_start[phi].append(grasp_once(*poses[phi], rho, True))
    bar.close()
    observer.close()
    return (*_grasp_edges(outcomes), outcomes)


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
        samples = split[False] or split[True]
        array = np.array(samples)
        mu = array.mean(axis=0) if array.size else np.empty(0)
        cov = (
            np.cov(array.T, ddof=0).reshape(-1)
            if array.size and len(array) > 1
            else np.zeros(mu.size**2)
        )
        rows.append(
            {
                "aspect_from": s,
                "action": action,
                "aspect_to": s2,
                "n": len(samples),
                "mu": mu.tolist(),
                "sigma": np.asarray(cov).reshape(-1).tolist(),
            }
        )
    return rows, grasp_aspects


# ------------------------------------------------------------------------------ files
def write_truth(
    out: Path,
    amap: AspectMap,
    orbit_rows: list[dict],
    grasp_rows: list[dict],
    grasp_aspects: set[str],
    actions: tuple[str, ...],
    info: dict,
) -> None:
    widths = regions(amap)
    nodes = [
        {"aspect": a, "kind": "visual", "width_deg": w, "centre_deg": c}
        for a, (w, c) in widths.items()
    ]
    nodes += [
        {"aspect": a, "kind": "grasp", "width_deg": None, "centre_deg": None}
        for a in sorted(grasp_aspects)
    ]
    meta = {"actions": ",".join(actions)}
    write_part(
        out, "gt_nodes", 0, pa.Table.from_pylist(nodes, schema=GT_NODES), meta, schema=GT_NODES
    )
    write_part(
        out,
        "gt_edges",
        0,
        pa.Table.from_pylist(orbit_rows + grasp_rows, schema=GT_EDGES),
        meta,
        schema=GT_EDGES,
    )
    lines = ["phi_deg,aspect"] + [
        f"{math.degrees(p):.3f},{a}" for p, a in zip(amap.phi, amap.aspects, strict=True)
    ]
    write_bytes_atomic(out / "aspect_map.csv", ("\n".join(lines) + "\n").encode())
    summary = dict(
        info,
        actions=list(actions),
        aspects=len(nodes),
        orbit_edges=len(orbit_rows),
        grasp_edges=len(grasp_rows),
        edges=len(orbit_rows) + len(grasp_rows),
    )
    write_bytes_atomic(out / "summary.json", (json.dumps(summary, indent=2) + "\n").encode())


def read_truth(truth_dir: Path = DEFAULT_DIR) -> Truth:
    truth_dir = Path(truth_dir)
    try:
        nodes = read_table(truth_dir, "gt_nodes", schema=GT_NODES)
        edges = read_table(truth_dir, "gt_edges", schema=GT_EDGES)
        summary = json.loads((truth_dir / "summary.json").read_text())
    except (TableError, OSError, json.JSONDecodeError) as exc:
        raise TruthError(
            f"{truth_dir}: no usable ground truth ({exc}); build it with "
            f"python -m analyze ground-truth --out {truth_dir}"
        ) from exc
    orbit = {
        (r["aspect_from"], r["aspect_to"]): r["mu"][0]
        for r in edges.to_pylist()
        if r["action"] == "ORBIT"
    }
    return Truth(nodes.column("aspect").to_pylist(), orbit, edges, tuple(summary["actions"]))


def plot_regions(amap: AspectMap, path: Path) -> None:
    """A polar plot of the aspect regions around the cube (angles in the cube-relative frame)."""
    import matplotlib  # lazily: it adds 0.3 s to the start of every command

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(amap.aspects))
    colours = plt.get_cmap("tab10")
    fig = plt.figure(figsize=(6.5, 6.5))
    ax = fig.add_subplot(projection="polar")
    width = amap.step
    for phi, aspect in zip(amap.phi, amap.aspects, strict=True):
        ax.bar(
            phi,
            1.0,
            width=width,
            bottom=0.0,
            color=colours(names.index(aspect) % 10),
            edgecolor="none",
        )
    for aspect, (w, c) in regions(amap).items():
        ax.text(
            math.radians(c), 1.18, f"{aspect}\n{w:.0f} deg", ha="center", va="center", fontsize=7
        )
    ax.set_yticks([])
    ax.set_ylim(0, 1.35)
    ax.set_title("Aspect regions: viewing angle of the robot about the cube (world frame)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def build(
    out: Path,
    actions: tuple[str, ...],
    seed: int,
    step_deg: float,
    validate: int,
    grasp_grid: tuple[int, int, int],
    grasp_starts: int,
    progress: bool,
    obj: str = DEFAULT_OBJECT,
    refine: Refinement = Refinement(),
) -> dict:
    amap = aspect_map(seed, step_deg, progress, obj)
    orbit_rows = [
        {
            "aspect_from": s,
            "action": "ORBIT",
            "aspect_to": s2,
            "n": n,
            "mu": [mu],
            "sigma": [std * std],
        }
        for (s, s2), (mu, n, std) in orbit_truth(amap).items()
    ]
    info: dict[str, Any] = {"seed": seed, "step_deg": step_deg}
    if obj != DEFAULT_OBJECT:  # the ARcube's summary stays as it was before the catalogue
        info["object"] = obj
    if validate:
        info["orbit_validation_samples"] = validate
        info["orbit_validation_agreement"] = validate_orbits(amap, seed, validate, progress, obj)
    grasp_rows: list[dict]
    grasp_aspects: set[str]
    outcomes: list[dict]
    grasp_rows, grasp_aspects, outcomes = [], set(), []
    if "GRASP" in actions:
        grasp_rows, grasp_aspects, outcomes = grasp_truth(
            amap, seed, grasp_grid, grasp_starts, progress, obj, refine
        )
        info["grasps"] = len(outcomes)
        if refine.start_deg > 0:
            info["grasp_refine_deg"] = refine.start_deg
            info["grasp_refine_rho"] = list(refine.rho)
            info["grasps_refined"] = sum(1 for r in outcomes if r.get("refined"))
    write_truth(out, amap, orbit_rows, grasp_rows, grasp_aspects, actions, info)
    if outcomes:
        lines = [json.dumps(row, sort_keys=True) for row in outcomes]
        write_bytes_atomic(out / "grasp_grid.jsonl", ("\n".join(lines) + "\n").encode())
    plot_regions(amap, out / "aspect_regions.png")
    return json.loads((out / "summary.json").read_text())


@dataclass(frozen=True)
class BuildDefaults:
    """What `python -m analyze ground-truth` builds unless told otherwise."""

    actions: str = "orbit,grasp"
    seed: int = 0  # the world seed: the cube's placement
    step_deg: float = 2.0  # angular step of the aspect map
    validate: int = 100  # (start, theta) pairs executed for real to check the map
    grasp_grid: str = "3,3,3"  # rho grid points per axis x,y,z
    grasp_starts: int = 3  # start poses per aspect region for GRASP
    # Refine the grasp grid where outcomes change, down to this many degrees of start angle
    # (0: the regular grid only) and these steps of rho (x, y, z, m). Off by default: a refined
    # build took more than 21 CPU-minutes (the regular grid ~2.5) and its agreement with the
    # simulator is not measured yet (docs/learner.md, the offline world).
    grasp_refine_deg: float = 0.0
    grasp_refine_rho: str = "0.0125,0.0125,0.01"


def add_command(subparsers) -> None:
    d = BuildDefaults()
    parser = subparsers.add_parser(
        "ground-truth",
        help="build the empirical ground-truth ATG",
        description=__doc__.split("\n")[0],
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help=f"output folder (default: {DEFAULT_DIR}, or {DEFAULT_DIR}/NAME for --object NAME "
        "other than the ARcube)",
    )
    parser.add_argument(
        "--object",
        default=DEFAULT_OBJECT,
        help=f"catalogue object to build the truth of (default: {DEFAULT_OBJECT})",
    )
    parser.add_argument(
        "--actions", default=d.actions, help=f"orbit or orbit,grasp (default: {d.actions})"
    )
    parser.add_argument("--seed", type=int, default=d.seed, help="world seed (cube placement)")
    parser.add_argument(
        "--step-deg",
        type=float,
        default=d.step_deg,
        help=f"angular step of the aspect map (default: {d.step_deg:g})",
    )
    parser.add_argument(
        "--validate",
        type=int,
        default=d.validate,
        help="(start, theta) pairs executed for real to check the map",
    )
    parser.add_argument(
        "--grasp-grid",
        default=d.grasp_grid,
        help=f"rho grid points per axis x,y,z (default: {d.grasp_grid})",
    )
    parser.add_argument(
        "--grasp-starts",
        type=int,
        default=d.grasp_starts,
        help="start poses per aspect region for GRASP: its centre and +/- a third "
        f"of its width (default: {d.grasp_starts})",
    )
    parser.add_argument(
        "--refine-deg",
        type=float,
        default=d.grasp_refine_deg,
        help="refine the grasp grid where outcomes change: start angles down to this many "
        f"degrees apart, 0 = the regular grid only (default: {d.grasp_refine_deg:g})",
    )
    parser.add_argument(
        "--refine-rho",
        default=d.grasp_refine_rho,
        help=f"... and rho down to these steps x,y,z in m (default: {d.grasp_refine_rho})",
    )
    parser.add_argument("--quiet", action="store_true")
    parser.set_defaults(run=_run)


def _run(args) -> int:
    try:
        actions = parse_actions(args.actions)
        grid = tuple(int(v) for v in args.grasp_grid.split(","))
        if len(grid) != 3 or min(grid) < 1:
            raise ValueError(f"--grasp-grid needs three counts >= 1, got {args.grasp_grid!r}")
        if not 0.1 <= args.step_deg <= 30 or args.seed < 0 or args.validate < 0:
            raise ValueError("--step-deg must be in [0.1, 30], --seed and --validate >= 0")
        refine_rho = tuple(float(v) for v in args.refine_rho.split(","))
        if len(refine_rho) != 3 or not all(math.isfinite(v) and v > 0 for v in refine_rho):
            raise ValueError(f"--refine-rho needs three steps > 0 in m, got {args.refine_rho!r}")
        if not (args.refine_deg == 0 or 0.1 <= args.refine_deg <= 30):
            raise ValueError(f"--refine-deg must be 0 or in [0.1, 30], got {args.refine_deg}")
    except ValueError as exc:
        raise AtgError(one_line(exc)) from None
    get_object(args.object)  # a CatalogueError is an AtgError: one line, exit 2
    out = args.out or truth_dir(args.object)
    summary = build(
        out,
        actions,
        args.seed,
        args.step_deg,
        args.validate,
        grid,
        args.grasp_starts,
        not args.quiet,
        args.object,
        Refinement(args.refine_deg, (refine_rho[0], refine_rho[1], refine_rho[2])),
    )
    print(json.dumps(summary, indent=2))
    return 0
