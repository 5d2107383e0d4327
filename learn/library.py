"""The model library: each object's learned ATG as a forward model, with its provenance.

`python -m learn library RUN_DIR... --out data/models/` replays each run's experience table (the
first --budget actions, with the run's own reward and learner config) and writes, per object,

    OUT/OBJECT/model_nodes/part-00000.parquet   aspect, visits
    OUT/OBJECT/model_edges/part-00000.parquet   aspect_from, action, aspect_to, n, mu, sigma
    OUT/OBJECT/model.json                       provenance + the same nodes and edges

Provenance: run id, object, policy, reward, selection rule, seed, budget (actions replayed), the
run's code version and the library's. Every run is read and replayed before anything is written,
so bad input (not a run, two runs of one object, a budget past a run's end) writes nothing.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa

from atglab.argtypes import positive_int
from atglab.config_io import to_dict
from atglab.errors import AtgError
from atglab.manifest import ManifestError, read_manifest
from atglab.objects import DEFAULT_OBJECT
from atglab.parts import TableError, file_metadata, read_table, write_bytes_atomic, write_part
from atglab.schemas import EDGE_FIELDS
from atglab.version import code_version
from learn._replay import ReplayError, replay, validate
from learn._run import load_config
from learn.forward import ModelEdge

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
class ObjectModel:
    """One object's forward model: aspects (with visit counts) and edges."""

    provenance: Provenance
    aspects: tuple[tuple[str, int], ...]  # (aspect, visits), sorted by aspect
    edges: tuple[ModelEdge, ...]  # sorted by (aspect_from, action, aspect_to)

    @property
    def object(self) -> str:
        return self.provenance.object

    def out_edges(self, aspect: str, action: str) -> tuple[ModelEdge, ...]:
        return tuple(e for e in self.edges if e.aspect_from == aspect and e.action == action)


def model_from_run(run_dir: Path, budget: int | None = None) -> ObjectModel:
    """Replay the first `budget` actions of RUN_DIR (all if None) into an ObjectModel."""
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
    atg = result.model.atg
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
    return ObjectModel(provenance, aspects, edges)


def model_json(model: ObjectModel) -> str:
    data = {
        "provenance": to_dict(model.provenance),
        "aspects": [{"aspect": a, "visits": v} for a, v in model.aspects],
        "edges": [to_dict(e) for e in model.edges],
    }
    return json.dumps(data, indent=2, sort_keys=True) + "\n"


def write_model(out: Path, model: ObjectModel) -> list[Path]:
    folder = Path(out) / model.object
    meta = file_metadata(
        model.provenance.code_version,
        {"provenance": json.dumps(to_dict(model.provenance), sort_keys=True)},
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
    return [*written, folder / "model.json"]


def build_library(runs: list[Path], out: Path, budget: int | None = None) -> list[ObjectModel]:
    """One model per run, one run per object; all built before any file is written."""
    models = [model_from_run(r, budget) for r in runs]
    seen: dict[str, str] = {}
    for m in models:
        if m.object in seen:
            raise LibraryError(
                f"two runs of object {m.object!r} ({seen[m.object]}, {m.provenance.run_id}); "
                "a library holds one model per object"
            )
        seen[m.object] = m.provenance.run_id
    for m in models:
        write_model(out, m)
    return models


def load_model(folder: Path) -> ObjectModel:
    path = Path(folder) / "model.json"
    try:
        data = json.loads(path.read_text())
        provenance = Provenance(**data["provenance"])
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
    return ObjectModel(provenance, aspects, edges)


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
        "library", help="each run's learned ATG as an object's forward model, with provenance"
    )
    parser.add_argument("run_dirs", type=Path, nargs="+", metavar="RUN_DIR")
    parser.add_argument("--out", type=Path, default=DEFAULT_LIBRARY)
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
        p = m.provenance
        print(
            f"{m.object}: {len(m.aspects)} aspects, {len(m.edges)} edges from {p.run_id} "
            f"({p.policy}, {p.reward}, rule {p.rule}, {p.budget} actions) "
            f"-> {args.out / m.object}"
        )
    return 0
