"""The empirical ground-truth ATG (paper, Results), which learned ATGs are scored against.

ORBIT: the robot (noise off) circles the cube in small steps through the collector's perception,
and every (start, theta) outcome follows from that aspect map. GRASP: a grid of rho executed from
start poses over each aspect, then RELEASE. The map and grid are analyze/truth/aspect_map.py and
grasp_grid.py; this module builds the truth from them, writes it and reads it back. With LIFT
and PLACE the truth covers every resting face (analyze/truth/lift_truth.py).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa

from analyze.truth.aspect_map import AspectMap, aspect_map, regions, validate_orbits
from analyze.truth.grasp_grid import grasp_truth
from analyze.truth.lift_edges import orbit_edges
from analyze.truth.lift_truth import LiftDesign, build_lift
from analyze.truth.refinement import NO_REFINEMENT, Refinement
from analyze.truth.regions_plot import plot_regions
from analyze.truth.tables import GT_EDGES, GT_NODES, TruthError
from atglab.cli import add_options, from_args, option
from atglab.errors import AtgError, one_line
from atglab.objects import DEFAULT_OBJECT, get_object
from atglab.parts import TableError, read_table, write_bytes_atomic, write_part
from collect.settings import parse_actions

DEFAULT_DIR = Path("data/ground_truth")


def truth_dir(obj: str = DEFAULT_OBJECT, root: Path = DEFAULT_DIR) -> Path:
    """Where an object's ground truth lives by default: the ARcube's where it always was."""
    return Path(root) if obj == DEFAULT_OBJECT else Path(root) / obj


TRUTH_ACTIONS = ("ORBIT", "GRASP", "LIFT", "PLACE")  # what a truth covers (RELEASE implied)
UPRIGHT_ACTIONS = ("ORBIT", "GRASP")  # the truth of the object upright only


def check_buildable(actions: tuple[str, ...]) -> None:
    """A TruthError for an action set the truth does not cover."""
    beyond = [a for a in actions if a not in TRUTH_ACTIONS]
    if beyond:
        raise TruthError(
            f"no ground truth exists for {', '.join(beyond)}: the truth covers ORBIT, GRASP, "
            "RELEASE, LIFT and PLACE"
        )


@dataclass(frozen=True)
class Truth:
    aspects: list[str]
    orbit: dict[tuple[str, str], float]  # (s, s') -> true circular mean theta
    edges: pa.Table  # every true edge (GT_EDGES)
    actions: tuple[str, ...]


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
    refine: Refinement = NO_REFINEMENT,
    lift: LiftDesign | None = None,
) -> dict:
    """Build the truth of `actions` into `out` and return its summary; with LIFT, every resting
    face's (analyze.truth.lift_truth, with `lift`'s design, the defaults' if None)."""
    check_buildable(actions)
    if "LIFT" in actions:
        design = lift or lift_design(BuildDefaults(), grasp_grid)
        return build_lift(out, seed, step_deg, validate, design, progress, obj)
    amap = aspect_map(seed, step_deg, progress, obj)
    orbit_rows, _ = orbit_edges(amap)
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
    plot_regions(amap.phi, amap.aspects, regions(amap), out / "aspect_regions.png")
    return json.loads((out / "summary.json").read_text())


@dataclass(frozen=True)
class BuildDefaults:
    """What `python -m analyze ground-truth` builds: its flags, and their defaults."""

    actions: str = option(
        "orbit,grasp",
        "the action sets the truth covers",
        metavar="{orbit|orbit,grasp|orbit,grasp,lift,place}",
    )
    seed: int = option(0, "world seed (cube placement)")
    step_deg: float = option(2.0, "angular step of the aspect map in degrees")
    validate: int = option(100, "(start, theta) pairs executed for real to check the map")
    grasp_grid: str = option("3,3,3", "rho grid points per axis x,y,z")
    grasp_starts: int = option(
        3, "start poses per aspect region for GRASP: its centre and +/- a third of its width"
    )
    # Off by default: a refined build took more than 21 CPU-minutes (the regular grid ~2.5) and
    # its agreement with the simulator is not measured yet (docs/learner.md, the offline world).
    grasp_refine_deg: float = option(
        0.0,
        "refine the grasp grid where outcomes change: start angles down to this many degrees "
        "apart, 0 = the regular grid only",
        flag="--refine-deg",
    )
    grasp_refine_rho: str = option(
        "0.0125,0.0125,0.01", "... and rho down to these steps x,y,z in m", flag="--refine-rho"
    )
    lift_starts: int = option(
        1,
        "with LIFT: chain start poses per aspect region on each resting face (GRASP, then "
        "RELEASE, LIFT and PLACE over the psi grid)",
    )
    psi_points: int = option(6, "with LIFT: PLACE psi grid points over the arms' reach")
    validate_chains: int = option(
        240, "with LIFT: fresh GRASP-LIFT-PLACE chains per resting face executed to check the truth"
    )
    lift_map_grid: str = option(
        "21,15",
        "with LIFT: the lift map's x,z grid points (y = 0) from one single-face view, from which "
        "LIFT and PLACE are predicted on every single-face view of a cube; 0,0 = none",
    )


def lift_design(d: BuildDefaults, grid: tuple[int, int, int]) -> LiftDesign:
    """The lift truth's design from the flags."""
    x, z = (int(v) for v in d.lift_map_grid.split(","))
    return LiftDesign(grid, d.lift_starts, d.psi_points, d.validate_chains, map_grid=(x, z))


def add_command(subparsers) -> None:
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
        "--object", default=DEFAULT_OBJECT, help="catalogue object to build the truth of"
    )
    add_options(parser, BuildDefaults)
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.set_defaults(run=_run)


def _run(args) -> int:
    d = from_args(BuildDefaults, args)
    try:
        actions = parse_actions(d.actions)
        check_buildable(actions)
        grid = tuple(int(v) for v in d.grasp_grid.split(","))
        if len(grid) != 3 or min(grid) < 1:
            raise ValueError(f"--grasp-grid needs three counts >= 1, got {d.grasp_grid!r}")
        if not 0.1 <= d.step_deg <= 30 or d.seed < 0 or d.validate < 0:
            raise ValueError("--step-deg must be in [0.1, 30], --seed and --validate >= 0")
        refine_rho = tuple(float(v) for v in d.grasp_refine_rho.split(","))
        if len(refine_rho) != 3 or not all(math.isfinite(v) and v > 0 for v in refine_rho):
            raise ValueError(f"--refine-rho needs three steps > 0 in m, got {d.grasp_refine_rho!r}")
        if not (d.grasp_refine_deg == 0 or 0.1 <= d.grasp_refine_deg <= 30):
            raise ValueError(f"--refine-deg must be 0 or in [0.1, 30], got {d.grasp_refine_deg}")
        lift_map = d.lift_map_grid.split(",")
        if len(lift_map) != 2 or not all(v.strip().isdigit() for v in lift_map):
            raise ValueError(f"--lift-map-grid needs two counts x,z, got {d.lift_map_grid!r}")
        if d.lift_starts < 1 or d.psi_points < 2 or d.validate_chains < 0:
            raise ValueError(
                "--lift-starts must be >= 1, --psi-points >= 2, --validate-chains >= 0"
            )
    except ValueError as exc:
        raise AtgError(one_line(exc)) from None
    get_object(args.object)  # a CatalogueError is an AtgError: one line, exit 2
    out = args.out or truth_dir(args.object)
    summary = build(
        out,
        actions,
        d.seed,
        d.step_deg,
        d.validate,
        grid,
        d.grasp_starts,
        not args.quiet,
        args.object,
        Refinement(d.grasp_refine_deg, (refine_rho[0], refine_rho[1], refine_rho[2])),
        lift_design(d, (grid[0], grid[1], grid[2])),
    )
    print(json.dumps(summary, indent=2))
    return 0
