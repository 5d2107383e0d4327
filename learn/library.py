"""The model library: each object's learned ATG as a forward model, with its provenance.

`python -m learn library RUN_DIR... --out data/models/` replays each run's experiences and writes,
per object, model_nodes/, model_edges/, model.json (provenance and the same graph) and ring.json
(learn.ring). The runs of one object are pooled by pushing every stored rho, run by run, into one
fresh ATG; every run is read and replayed before anything is written (docs/objects.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa

from atglab.argtypes import positive_int
from atglab.config_io import to_dict
from atglab.errors import AtgError
from atglab.manifest import ManifestError, read_manifest
from atglab.objects import DEFAULT_OBJECT
from atglab.parts import TableError, file_metadata, read_table, write_bytes_atomic, write_part
from atglab.schemas import EDGE_FIELDS
from atglab.version import code_version
from learn._atg import ATG
from learn._replay import ReplayError, replay, validate
from learn._run import load_config
from learn.forward import ModelEdge, predict
from learn.ring import (
    Ring,
    RingError,
    fit_ring,
    fit_ring_sequence,
    ring_loglik,
    sequence_loglik,
    smooth_bearings,
)

MODEL_NODES = pa.schema([("object", pa.string()), ("aspect", pa.string()), ("visits", pa.int64())])
MODEL_EDGES = pa.schema([("object", pa.string()), *EDGE_FIELDS])

DEFAULT_LIBRARY = Path("data/models")


class LibraryError(AtgError, ValueError):
    """A run cannot become a model, or a library folder cannot be read."""


@dataclass(frozen=True)
class Provenance:
    run_id: str
    object: str
    policy: str
    reward: str
    rule: str
    seed: int
    budget: int  # actions replayed (the first `budget` of the run)
    run_code_version: str
    code_version: str  # the library build's


@dataclass(frozen=True)
class GraspSample:
    """One GRASP experience with where the robot stood: its bearing on the model's ring (rad,
    the ring's frame) and that estimate's std, from the run's whole action sequence
    (learn.ring.smooth_bearings; 0 where the bearing is known, as in the ground truth)."""

    aspect_from: str
    rho: tuple[float, ...]
    aspect_to: str
    bearing: float
    bearing_std: float

    def to_dict(self) -> dict:
        return {
            "aspect_from": self.aspect_from,
            "rho": list(self.rho),
            "aspect_to": self.aspect_to,
            "bearing": self.bearing,
            "bearing_std": self.bearing_std,
        }

    @classmethod
    def from_dict(cls, d: dict) -> GraspSample:
        return cls(
            str(d["aspect_from"]),
            tuple(float(v) for v in d["rho"]),
            str(d["aspect_to"]),
            float(d["bearing"]),
            float(d["bearing_std"]),
        )


@dataclass(frozen=True)
class ObjectModel:
    """One object's forward model: aspects (with visit counts) and edges, from one run or pooled
    from several (`runs`, in run-id order)."""

    runs: tuple[Provenance, ...]
    aspects: tuple[tuple[str, int], ...]  # (aspect, visits), sorted by aspect
    edges: tuple[ModelEdge, ...]  # sorted by (aspect_from, action, aspect_to)
    # The aspect ring fitted to the model's ORBIT samples (learn.ring), None when no ring fits
    # better than the ATG itself (ring_note says why): identification's bearing filter.
    ring: Ring | None = None
    ring_note: str = ""
    # Every GRASP of the runs with its bearing on `ring` (none without a ring): what ties a
    # grasp's outcome to where around the object it was made (use.grasp_bearing).
    grasps: tuple[GraspSample, ...] = ()

    def __post_init__(self) -> None:
        if not self.runs or len({p.object for p in self.runs}) != 1:
            raise ValueError("a model comes from one or more runs of a single object")

    @property
    def object(self) -> str:
        return self.runs[0].object

    @property
    def provenance(self) -> Provenance:
        """The run a single-run model came from (a pooled model has several: `runs`)."""
        if len(self.runs) != 1:
            raise ValueError(f"{self.object}'s model is pooled from {len(self.runs)} runs")
        return self.runs[0]

    @property
    def run_id(self) -> str:
        """The run id, or the pooled runs' ids joined by '+'."""
        return "+".join(p.run_id for p in self.runs)

    @property
    def budget(self) -> int:
        """Actions behind the model (summed over pooled runs)."""
        return sum(p.budget for p in self.runs)

    def out_edges(self, aspect: str, action: str) -> tuple[ModelEdge, ...]:
        return tuple(e for e in self.edges if e.aspect_from == aspect and e.action == action)


@dataclass(frozen=True)
class _Replayed:
    """One run replayed: its provenance, its ATG and the n = 1 prior width it was built with."""

    provenance: Provenance
    atg: ATG
    prior_width: float
    # The run's actions in order (first aspect; action, ORBIT theta or 0, aspect after): what
    # the sequence ring fit tracks the bearing along (learn.ring.fit_ring_sequence).
    sequence: tuple[str, tuple[tuple[str, float, str], ...]] = ("", ())
    # Its GRASPs: (position in the sequence, rho, aspect before, aspect after).
    grasps: tuple[tuple[int, tuple[float, ...], str, str], ...] = ()


def _replay_run(run_dir: Path, budget: int | None = None) -> _Replayed:
    """Replay the first `budget` actions of RUN_DIR (all if None)."""
    run_dir = Path(run_dir)
    try:
        manifest = read_manifest(run_dir)
    except ManifestError as exc:
        raise LibraryError(str(exc)) from exc
    world = manifest.config.get("world", {})
    obj = world.get("object", DEFAULT_OBJECT)  # runs from before the catalogue: the ARcube
    try:
        config = load_config(run_dir)
        table = read_table(run_dir, "experiences")
    except (ReplayError, TableError) as exc:
        raise LibraryError(" ".join(str(exc).split())) from exc
    table = table.sort_by("step")
    if budget is not None:
        if budget < 1 or budget > table.num_rows:
            raise LibraryError(
                f"{run_dir}: --budget {budget} is outside the run's 1..{table.num_rows} actions"
            )
        table = table.slice(0, budget)
    reward = manifest.reward
    try:
        result = replay(validate(table), reward, config)
    except ReplayError as exc:
        raise LibraryError(f"{run_dir}: {' '.join(str(exc).split())}") from exc
    provenance = Provenance(
        run_id=manifest.run_id,
        object=str(obj),
        policy=manifest.policy,
        reward=reward,
        rule=config.rule,
        seed=manifest.seed,
        budget=table.num_rows,
        run_code_version=manifest.code_version,
        code_version=code_version(),
    )
    rows = table.select(["action", "rho", "aspect_before", "aspect_after"]).to_pylist()
    sequence = (
        str(rows[0]["aspect_before"]),
        tuple(
            (r["action"], float(r["rho"][0]) if r["action"] == "ORBIT" else 0.0, r["aspect_after"])
            for r in rows
        ),
    )
    grasps = tuple(
        (i, tuple(float(v) for v in r["rho"]), r["aspect_before"], r["aspect_after"])
        for i, r in enumerate(rows)
        if r["action"] == "GRASP"
    )
    return _Replayed(provenance, result.model.atg, config.prior_width, sequence, grasps)


def _settings(r: _Replayed) -> str:
    """What pooled runs must share: the action boxes and the n = 1 prior width."""
    spaces = {k: to_dict(v) for k, v in r.atg.spaces.items()}
    return json.dumps({"spaces": spaces, "prior_width": r.prior_width}, sort_keys=True, default=str)


def _pool(replayed: list[_Replayed]) -> ATG:
    """One ATG holding every rho of every run's edges, run after run (their pooled fit)."""
    first = replayed[0]
    pooled = ATG(first.atg.spaces, first.prior_width)
    step = 0
    for r in replayed:
        for (s, action, s2), edge in r.atg.edges.items():
            for rho in edge.rhos:
                pooled.observe(s, action, np.asarray(rho, float), s2, step)
                step += 1
    return pooled


def _grasp_samples(ring: Ring | None, replayed: list[_Replayed]) -> tuple[GraspSample, ...]:
    """Every GRASP of the runs with the bearing the run's smoothed filter puts it at."""
    if ring is None:
        return ()
    out = []
    for r in replayed:
        if not r.grasps:
            continue
        bearings = smooth_bearings(ring, r.sequence)
        for i, rho, s, s2 in r.grasps:
            out.append(GraspSample(s, rho, s2, *bearings[i]))
    return tuple(out)


def _model(
    runs: tuple[Provenance, ...], atg: ATG, replayed: list[_Replayed] | None = None
) -> ObjectModel:
    edges = tuple(
        ModelEdge(
            k[0],
            k[1],
            k[2],
            int(e.n),
            tuple(float(v) for v in e.mu),
            tuple(float(v) for v in e.sigma.reshape(-1)),
        )
        for k, e in sorted(atg.edges.items())
    )
    aspects = tuple((a, int(atg.nodes[a].visits)) for a in sorted(atg.nodes))
    replayed = replayed or []
    sequences = tuple(r.sequence for r in replayed)
    ring, note = _ring(atg, edges, [a for a, _ in aspects], sequences)
    return ObjectModel(runs, aspects, edges, ring, note, _grasp_samples(ring, replayed))


def _ring(
    atg: ATG, edges: tuple[ModelEdge, ...], vocab: list[str], sequences: tuple = ()
) -> tuple[Ring | None, str]:
    """The ring fitted to every ORBIT sample the ATG stored, kept only if it explains them
    better than the ATG's own edges do (Akaike's criterion: mean log-likelihood less the
    parameters per sample): a cube whose bare sides look alike
    (one aspect on two arcs) has no ring of distinct arcs, and its ATG is the better model.
    With the runs' `sequences` the widths and softness are then refitted to their whole action
    sequences (learn.ring.fit_ring_sequence, from the fit to the samples: on root seed 0 it
    identified 48/50 against 47/50, its widths nearer the poses', docs/objects.md); the AIC test
    scores it on the same ORBIT samples."""
    samples = [
        (s, float(rho[0]), s2)
        for (s, action, s2), e in atg.edges.items()
        if action == "ORBIT"
        for rho in e.rhos
    ]
    try:
        ring = fit_ring(samples)
        seq_note = ""
        if sequences:
            ring = fit_ring_sequence(sequences, ring)
            seq_note = f"; sequence fit {sequence_loglik(ring, sequences):.1f} nats over the runs"
            ring = dataclasses.replace(ring, loglik=ring_loglik(ring, samples))
    except RingError as exc:
        return None, f"no ring: {exc}"
    table: dict[str, list[ModelEdge]] = {}
    for e in edges:
        if e.action == "ORBIT":
            table.setdefault(e.aspect_from, []).append(e)
    arcs = set(ring.labels)
    outcomes = [*vocab, "?"]
    logs = []
    for s, theta, s2 in samples:
        if s in arcs and s2 in arcs:
            p = predict(table.get(s, ()), (theta,), outcomes)
            logs.append(math.log(max(float(p[outcomes.index(s2)]), 1e-300)))
    atg_ll = float(np.mean(logs))
    # Akaike's penalty (parameters per experience): in-sample, the ATG's ~3 parameters per
    # ORBIT edge (mean, width, count share) fit its own samples better than the ring's K.
    n = len(logs)
    k_atg = 3 * sum(len(v) for v in table.values())
    k_ring = len(ring.labels)  # K - 1 widths and the softness
    ring_aic, atg_aic = ring.loglik - k_ring / n, atg_ll - k_atg / n
    verdict = (
        f"ring {ring.loglik:.3f} - {k_ring}/{n} vs ATG {atg_ll:.3f} - {k_atg}/{n} "
        f"nats per ORBIT (AIC, in-sample){seq_note}"
    )
    if ring_aic <= atg_aic:
        return None, f"no ring: {verdict}"
    return ring, verdict


def _pooled(replayed: list[_Replayed]) -> ObjectModel:
    """One object's model from its replayed runs (one or more), in run-id order."""
    replayed = sorted(replayed, key=lambda r: r.provenance.run_id)
    runs = tuple(r.provenance for r in replayed)
    ids = [p.run_id for p in runs]
    if len({p.object for p in runs}) != 1:
        raise LibraryError(f"runs of different objects cannot be pooled: {', '.join(ids)}")
    twice = sorted({i for i in ids if ids.count(i) > 1})
    if twice:
        raise LibraryError(f"run {twice[0]!r} given twice for object {runs[0].object!r}")
    if len(replayed) == 1:
        return _model(runs, replayed[0].atg, replayed)
    if len({_settings(r) for r in replayed}) != 1:
        raise LibraryError(
            f"runs of {runs[0].object!r} differ in their ATG settings (action boxes or prior "
            f"width) and cannot be pooled: {', '.join(ids)}"
        )
    return _model(runs, _pool(replayed), replayed)


def model_json(model: ObjectModel) -> str:
    data = {
        "runs": [to_dict(p) for p in model.runs],
        "aspects": [{"aspect": a, "visits": v} for a, v in model.aspects],
        "edges": [to_dict(e) for e in model.edges],
    }
    return json.dumps(data, indent=2, sort_keys=True) + "\n"


def write_model(out: Path, model: ObjectModel) -> list[Path]:
    folder = Path(out) / model.object
    meta = file_metadata(
        model.runs[0].code_version,
        {"runs": json.dumps([to_dict(p) for p in model.runs], sort_keys=True)},
    )
    nodes = {
        "object": [model.object] * len(model.aspects),
        "aspect": [a for a, _ in model.aspects],
        "visits": [v for _, v in model.aspects],
    }
    edges = {
        "object": [model.object] * len(model.edges),
        "aspect_from": [e.aspect_from for e in model.edges],
        "action": [e.action for e in model.edges],
        "aspect_to": [e.aspect_to for e in model.edges],
        "n": [e.n for e in model.edges],
        "mu": [list(e.mu) for e in model.edges],
        "sigma": [list(e.sigma) for e in model.edges],
    }
    written = [
        write_part(folder, "model_nodes", 0, nodes, meta, schema=MODEL_NODES),
        write_part(folder, "model_edges", 0, edges, meta, schema=MODEL_EDGES),
    ]
    write_bytes_atomic(folder / "model.json", model_json(model).encode())
    ring = {
        "object": model.object,
        "runs": [p.run_id for p in model.runs],
        "code_version": model.runs[0].code_version,
        "ring": None if model.ring is None else model.ring.to_dict(),
        "note": model.ring_note,
        "grasps": [g.to_dict() for g in model.grasps],
    }
    write_bytes_atomic(folder / "ring.json", (json.dumps(ring, indent=2) + "\n").encode())
    return [*written, folder / "model.json", folder / "ring.json"]


def build_library(runs: list[Path], out: Path, budget: int | None = None) -> list[ObjectModel]:
    """One model per object, pooled from all its runs; all built before any file is written."""
    by_object: dict[str, list[_Replayed]] = {}
    for run in runs:
        r = _replay_run(run, budget)
        by_object.setdefault(r.provenance.object, []).append(r)
    models = [_pooled(v) for v in by_object.values()]
    for m in models:
        write_model(out, m)
    return models


def load_model(folder: Path) -> ObjectModel:
    path = Path(folder) / "model.json"
    try:
        data = json.loads(path.read_text())
        if "runs" in data:
            runs = tuple(Provenance(**p) for p in data["runs"])
        else:  # a library written before models could be pooled
            runs = (Provenance(**data["provenance"]),)
        aspects = tuple((a["aspect"], int(a["visits"])) for a in data["aspects"])
        edges = tuple(
            ModelEdge(
                e["aspect_from"],
                e["action"],
                e["aspect_to"],
                int(e["n"]),
                tuple(float(v) for v in e["mu"]),
                tuple(float(v) for v in e["sigma"]),
            )
            for e in data["edges"]
        )
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise LibraryError(f"{path}: not a usable model ({exc})") from exc
    ring, note = None, "no ring.json (a library built before rings)"
    grasps: tuple[GraspSample, ...] = ()
    ring_path = Path(folder) / "ring.json"
    if ring_path.exists():
        try:
            data = json.loads(ring_path.read_text())
            ring = None if data["ring"] is None else Ring.from_dict(data["ring"])
            note = str(data.get("note", ""))
            # A library built before grasps had bearings has none: the planner's aspect model.
            grasps = tuple(GraspSample.from_dict(g) for g in data.get("grasps", ()))
        except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
            raise LibraryError(f"{ring_path}: not a usable ring ({exc})") from exc
    return ObjectModel(runs, aspects, edges, ring, note, grasps)


def load_library(root: Path, objects: list[str] | None = None) -> dict[str, ObjectModel]:
    """The models under ROOT (every OBJECT/model.json), or just `objects`, in the order asked."""
    root = Path(root)
    if objects is None:
        folders = sorted(p.parent for p in root.glob("*/model.json"))
        if not folders:
            raise LibraryError(f"{root}: no models (build them with python -m learn library)")
    else:
        folders = [root / name for name in objects]
    models = {}
    for folder in folders:
        if not (folder / "model.json").exists():
            raise LibraryError(f"{folder}: no model.json (object not in the library)")
        model = load_model(folder)
        models[model.object] = model
    return models


# ------------------------------------------------------------------------ the CLI
def add_command(subparsers: argparse._SubParsersAction) -> None:
    """Register `library` with the `python -m learn` parser."""
    parser = subparsers.add_parser(
        "library",
        help="each object's learned ATG (pooled over its runs) as its forward model, with "
        "provenance",
    )
    parser.add_argument(
        "run_dirs",
        type=Path,
        nargs="+",
        metavar="RUN_DIR",
        help="run folders with their replayed ATG (learn replay); runs of one object pool",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_LIBRARY,
        help="library folder: one subfolder per object",
    )
    parser.add_argument(
        "--budget",
        type=positive_int,
        default=None,
        help="replay only the first N actions (default: all)",
    )
    parser.set_defaults(run=_run_command)


def _run_command(args: argparse.Namespace) -> int:
    # A LibraryError is an AtgError: the dispatcher's cli_main makes it one line and exit 2.
    models = build_library(args.run_dirs, args.out, args.budget)
    for m in models:
        runs = ", ".join(
            f"{p.run_id} ({p.policy}, {p.reward}, rule {p.rule}, seed {p.seed}, {p.budget} actions)"
            for p in m.runs
        )
        print(
            f"{m.object}: {len(m.aspects)} aspects, {len(m.edges)} edges from {runs} "
            f"-> {args.out / m.object}; {m.ring_note}"
        )
    return 0
