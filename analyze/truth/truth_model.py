"""The ground truth as a model library: what the planner is on the oracle's side.

`python -m analyze truth-model --out DIR` writes an object's ground-truth ATG (its truth for an
action set, analyze.truth.cache: built on first use, like `analyze score`) in the format `python
-m learn library` writes, so `python -m use plan --models DIR` plans on the truth with the very
code that plans on a learned model:

- edges: the truth's own (gt_edges): every (s, a, s') its ORBIT map and grasp grid showed (with
  LIFT and PLACE, its maps and chains on every resting face: analyze.truth.lift_truth), with the
  count, mean and covariance of the rhos that did it (analyze.truth.aspect_map, grasp_grid);
  PLACE's over the psi a learner commands (`place_edges`, from the rows the lift world answers
  from: analyze.truth.lift_world.LiftData.outcomes);
- aspects: every aspect of the truth, its visits the map cells it covers plus the executed
  grasps and releases that ended in it;
- ring: the aspect map's arcs themselves (their order, starts and widths as measured, the map's
  angular step as the boundaries' softness); None when an aspect covers two arcs of the map
  (a ring's arcs are distinct aspects), as for a learned model whose ring does not fit.

The provenance is one entry, policy "truth", budget 0 (no learning actions), the truth's seed.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path

from analyze.truth.cache import cached_truth
from analyze.truth.ground_truth import read_truth
from analyze.truth.lift_world import load_lift
from atglab.errors import AtgError
from atglab.objects import DEFAULT_OBJECT, get_object
from atglab.version import code_version
from collect.settings import action_set
from learn.forward import ModelEdge
from learn.library import GraspSample, ObjectModel, Provenance, write_model
from learn.ring import Ring

DEFAULT_OUT = Path("data/models-truth")


def map_ring(aspects: list[str], step_deg: float) -> tuple[Ring | None, str]:
    """The ring of an aspect map's arcs (runs of one aspect, cyclic; the map's cells are
    evenly spaced in increasing bearing), or None and why not."""
    n = len(aspects)
    # Rotate so that the map starts at an arc's first cell (the circle has no first arc).
    first = next((i for i in range(n) if aspects[i] != aspects[i - 1]), None)
    if first is None:
        return None, "no ring: the map shows one aspect all round"
    labels, starts = [], []
    for k in range(n):
        i = (first + k) % n
        if k == 0 or aspects[i] != aspects[i - 1]:
            labels.append(aspects[i])
            starts.append(k * 2 * math.pi / n)
    twice = sorted({a for a in labels if labels.count(a) > 1})
    if twice:
        return None, f"no ring: {twice[0]!r} covers {labels.count(twice[0])} arcs of the map"
    ring = Ring(tuple(labels), tuple(starts), math.radians(step_deg), experiences=0, loglik=0.0)
    return ring, f"the aspect map's {len(labels)} arcs at {step_deg:g} deg"


def truth_model(truth_dir: Path) -> ObjectModel:
    """The truth under `truth_dir` as one object's model (module docstring)."""
    truth = read_truth(truth_dir)  # a TruthError is an AtgError: one line, exit 2
    summary = json.loads((Path(truth_dir) / "summary.json").read_text())
    obj = str(summary.get("object", DEFAULT_OBJECT))  # the ARcube's summary names no object
    rows = truth.edges.to_pylist()
    if (Path(truth_dir) / "lift_chains.jsonl").exists():
        outcomes = load_lift(Path(truth_dir)).outcomes
        place = place_edges([r for face_rows in outcomes.values() for r in face_rows])
        rows = [r for r in rows if r["action"] != "PLACE"] + place
    edges = tuple(
        sorted(
            (
                ModelEdge(
                    r["aspect_from"],
                    r["action"],
                    r["aspect_to"],
                    int(r["n"]),
                    tuple(float(v) for v in r["mu"]),
                    tuple(float(v) for v in r["sigma"]),
                )
                for r in rows
            ),
            key=lambda e: (e.aspect_from, e.action, e.aspect_to),
        )
    )
    lines = (Path(truth_dir) / "aspect_map.csv").read_text().splitlines()[1:]
    cells = [line.split(",", 1)[1] for line in lines]
    visits = Counter(cells)
    for e in edges:
        if e.action != "ORBIT":
            visits[e.aspect_to] += e.n
    for a in {*truth.aspects, *(e.aspect_from for e in edges)}:
        visits.setdefault(a, 0)
    ring, note = map_ring(cells, float(summary["step_deg"]))
    grasps = truth_grasps(Path(truth_dir), ring, lines)
    version = code_version()
    provenance = Provenance(
        run_id=f"truth-{Path(truth_dir).name}",
        object=obj,
        policy="truth",
        reward="none",
        rule="none",
        seed=int(summary["seed"]),
        budget=0,
        run_code_version=version,
        code_version=version,
    )
    return ObjectModel((provenance,), tuple(sorted(visits.items())), edges, ring, note, grasps)


def place_edges(chains: list[dict]) -> list[dict]:
    """The lift truth's PLACE edges over the psi a learner commands: each executed psi point
    stands for the psi nearer to it than to its neighbours, the ends for every psi the world
    clips to them (analyze.truth.resting.psi_grid), so a PLACE sample is that interval of
    U[-pi, pi]; an edge's mean and variance are its samples' intervals pooled (a learned edge's
    psi are commanded ones, and the truth's points alone would put its ends' edges at the reach,
    far from where a learner saw them)."""
    places = [(c["aspect_lifted"], p["aspect"], p["psi"]) for c in chains for p in c["places"]]
    points = sorted({psi for _, _, psi in places})
    cuts = [-math.pi, *((a + b) / 2 for a, b in zip(points, points[1:], strict=False)), math.pi]
    span = {psi: (cuts[k], cuts[k + 1]) for k, psi in enumerate(points)}
    pooled: dict[tuple[str, str], list[float]] = {}
    for s, s2, psi in places:
        pooled.setdefault((s, s2), []).append(psi)
    rows = []
    for (s, s2), psis in sorted(pooled.items()):
        lo = [span[p][0] for p in psis]
        hi = [span[p][1] for p in psis]
        width = sum(h - low for low, h in zip(lo, hi, strict=True))
        mean = sum((h * h - low * low) / 2 for low, h in zip(lo, hi, strict=True)) / width
        second = sum((h**3 - low**3) / 3 for low, h in zip(lo, hi, strict=True)) / width
        var = max(second - mean * mean, 0.0)
        rows.append(
            {
                "aspect_from": s,
                "action": "PLACE",
                "aspect_to": s2,
                "n": len(psis),
                "mu": [mean],
                "sigma": [var],
            }
        )
    return rows


def truth_grasps(truth_dir: Path, ring: Ring | None, map_lines: list[str]) -> tuple:
    """The grasp grid's grasps (grasp_grid.jsonl) with their start bearings on the map's ring
    (map_ring's origin is the first cell of its first arc; bearings are known: std 0)."""
    path = truth_dir / "grasp_grid.jsonl"
    if ring is None or not path.exists():
        return ()
    aspects = [line.split(",", 1)[1] for line in map_lines]
    phis = [math.radians(float(line.split(",", 1)[0])) for line in map_lines]
    first = next(i for i in range(len(aspects)) if aspects[i] != aspects[i - 1])
    out = []
    for line in path.read_text().splitlines():
        row = json.loads(line)
        bearing = (math.radians(row["phi_deg"]) - phis[first]) % (2 * math.pi)
        out.append(
            GraspSample(
                row["aspect_from"], tuple(row["rho"]), row["aspect_to"], float(bearing), 0.0
            )
        )
    return tuple(out)


def add_command(subparsers) -> None:
    parser = subparsers.add_parser(
        "truth-model",
        help="the ground truth as a model library (python -m use plan --models OUT: the oracle)",
        description=__doc__.split("\n")[0],
    )
    parser.add_argument(
        "--object", default=DEFAULT_OBJECT, help="catalogue object whose truth to write"
    )
    parser.add_argument(
        "--actions",
        type=action_set,
        default="orbit,grasp",
        metavar="{orbit|orbit,grasp|orbit,grasp,lift,place}",
        help="the action set of the truth",
    )
    parser.add_argument(
        "--truth",
        type=Path,
        default=None,
        help="a ground-truth folder to write instead (its own object and actions; default: the "
        "object's and action set's truth under data/ground_truth, built on first use)",
    )
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, help="library folder: one subfolder per object"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars while building")
    parser.set_defaults(run=_run)


def _run(args) -> int:
    if args.truth is None:
        get_object(args.object)  # a CatalogueError is an AtgError: one line, exit 2
        folder = cached_truth(args.object, args.actions, progress=not args.quiet)
    else:
        folder = args.truth
    model = truth_model(folder)
    if args.truth is None and model.object != args.object:
        raise AtgError(f"{folder}: the truth of {model.object}, not of {args.object}")
    write_model(args.out, model)
    print(
        f"{model.object}: {len(model.aspects)} aspects, {len(model.edges)} edges from the ground "
        f"truth {folder} -> {args.out / model.object}; {model.ring_note}"
    )
    return 0
