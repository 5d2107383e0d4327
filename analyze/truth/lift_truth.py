"""The ground truth with LIFT and PLACE: every resting face's dense ORBIT map, its GRASP, RELEASE
and LIFT outcomes per view and PLACE outcomes over psi per lifted aspect, each transition with its
probability mass (analyze.truth.lift_edges), checked against fresh simulator chains
(analyze.truth.lift_validate). `python -m analyze ground-truth --actions orbit,grasp,lift,place`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa

from analyze.truth.aspect_map import AspectMap, aspect_map, regions, validate_orbits
from analyze.truth.grasp_grid import rho_grid
from analyze.truth.grasp_model import GraspRule, hold_probability
from analyze.truth.lift_edges import Key, chain_samples, merge_edges, orbit_edges, reweighted
from analyze.truth.lift_grid import chain_rows
from analyze.truth.lift_map import map_rows, predictive_rows, symmetric
from analyze.truth.lift_validate import validate_chains
from analyze.truth.resting import RESTING_FACES, UPRIGHT, psi_grid
from analyze.truth.tables import GT_EDGES, GT_MASS, GT_NODES, TruthError
from atglab.objects import DEFAULT_OBJECT
from atglab.parts import TableError, read_table, write_bytes_atomic, write_part

MASS_MIN = 0.01  # completeness is also reported over the transitions of at least this mass


@dataclass(frozen=True)
class LiftDesign:
    """What the lift truth executes on each resting face (analyze.truth.ground_truth's flags)."""

    grid: tuple[int, int, int]  # rho grid points per axis
    starts: int  # chain start poses per aspect region
    psi_points: int  # PLACE psi grid points over the arms' reach
    chains_validate: int  # fresh validation chains per face
    faces: tuple[str, ...] = RESTING_FACES
    map_grid: tuple[int, int] = (0, 0)  # the lift map's x, z points (analyze.truth.lift_map)


@dataclass
class _Faces:
    """What the faces contribute, gathered face by face."""

    maps: dict[str, AspectMap]
    orbit_rows: list[dict]
    samples: list[dict]
    mass: list[dict]
    chains: dict[str, list[dict]]
    map_rows: list[dict]
    outcomes: dict[str, list[dict]]  # per face, the rows RELEASE, LIFT and PLACE come from
    grasp_aspects: set[str]
    lifted_aspects: set[str]
    orbit_agreement: dict[str, float]


def build_lift(
    out: Path,
    seed: int,
    step_deg: float,
    validate: int,
    design: LiftDesign,
    progress: bool,
    obj: str = DEFAULT_OBJECT,
) -> dict:
    """Build, validate and write the lift truth into `out`; its summary."""
    psis = psi_grid(design.psi_points)
    faces = _Faces({}, [], [], [], {}, [], {}, set(), set(), {})
    for face in design.faces:
        amap = aspect_map(seed, step_deg, progress, obj, face)
        faces.maps[face] = amap
        rows, mass = orbit_edges(amap)
        faces.orbit_rows += rows
        faces.mass += [_mass_row(face, k, m) for k, m in mass.items()]
        if validate:
            faces.orbit_agreement[face] = validate_orbits(amap, seed, validate, progress, obj, face)
        chains = chain_rows(
            amap, seed, face, rho_grid(design.grid), design.starts, psis, progress, obj
        )
        faces.chains[face] = chains
        rule = GraspRule.of(chains)
        if face == UPRIGHT and min(design.map_grid) > 0 and symmetric(obj):
            faces.map_rows = map_rows(seed, rule.face_on, design.map_grid, psis, progress, obj)
        hold = hold_probability(amap, rule)
        outcomes = predictive_rows(chains, faces.map_rows, rule.face_on, obj)
        faces.outcomes[face] = outcomes
        samples, chain_mass, grasped, lifted = chain_samples(
            reweighted(chains, hold), psis, reweighted(outcomes, hold)
        )
        faces.samples.append(samples)
        faces.mass += [_mass_row(face, k, m) for k, m in chain_mass.items()]
        faces.grasp_aspects |= grasped
        faces.lifted_aspects |= lifted
    edges = _orbit_unique(faces.orbit_rows) + merge_edges(faces.samples)
    truth = {(r["aspect_from"], r["action"], r["aspect_to"]) for r in edges}
    info: dict[str, Any] = {
        "seed": seed,
        "step_deg": step_deg,
        "faces": list(design.faces),
        "grasp_grid": list(design.grid),
        "chain_starts": design.starts,
        "psi_grid": [[p.psi, round(p.mass, 6)] for p in psis],
    }
    if faces.map_rows:
        info["lift_map_grid"] = list(design.map_grid)
        info["lift_map_chains"] = len(faces.map_rows)
    if obj != DEFAULT_OBJECT:
        info["object"] = obj
    if validate:
        info["orbit_validation_samples"] = validate
        info["orbit_validation_agreement"] = faces.orbit_agreement
    if design.chains_validate:
        info["chain_validation"] = validate_chains(
            faces.chains, truth, seed, design.chains_validate, progress, obj, faces.outcomes
        )
    _write(out, faces, edges, info)
    return json.loads((out / "summary.json").read_text())


def _mass_row(face: str, key: Key, mass: float) -> dict:
    return {
        "face": face,
        "aspect_from": key[0],
        "action": key[1],
        "aspect_to": key[2],
        "mass": mass,
    }


def _orbit_unique(rows: list[dict]) -> list[dict]:
    """The ORBIT rows; a TruthError if two faces showed the same (s, s') (their regions would
    merge into one edge with no single mean)."""
    keys = [(r["aspect_from"], r["aspect_to"]) for r in rows]
    if len(set(keys)) != len(keys):
        shared = sorted({k for k in keys if keys.count(k) > 1})
        raise TruthError(f"ORBIT edges seen on two resting faces: {shared[:3]}")
    return rows


def _nodes(faces: _Faces, edges: list[dict]) -> list[dict]:
    """Visual aspects with their region (on the first face showing them), then grasp and lifted
    aspects, then any outcome aspect no map shows (a PLACE's retreat view)."""
    nodes: dict[str, dict] = {}
    for amap in faces.maps.values():
        for a, (w, c) in regions(amap).items():
            nodes.setdefault(a, {"aspect": a, "kind": "visual", "width_deg": w, "centre_deg": c})
    for kind, aspects in (("grasp", faces.grasp_aspects), ("lifted", faces.lifted_aspects)):
        for a in sorted(aspects):
            nodes.setdefault(a, {"aspect": a, "kind": kind, "width_deg": None, "centre_deg": None})
    for r in edges:
        for a in (r["aspect_from"], r["aspect_to"]):
            nodes.setdefault(
                a, {"aspect": a, "kind": "visual", "width_deg": None, "centre_deg": None}
            )
    return list(nodes.values())


def _write(out: Path, faces: _Faces, edges: list[dict], info: dict) -> None:
    meta = {"actions": "orbit,grasp,lift,place"}
    nodes = _nodes(faces, edges)
    for name, rows, schema in (
        ("gt_nodes", nodes, GT_NODES),
        ("gt_edges", edges, GT_EDGES),
        ("gt_mass", faces.mass, GT_MASS),
    ):
        write_part(out, name, 0, pa.Table.from_pylist(rows, schema=schema), meta, schema=schema)
    lines = ["face,phi_deg,aspect"] + [
        f"{face},{math.degrees(p):.3f},{a}"
        for face, amap in faces.maps.items()
        for p, a in zip(amap.phi, amap.aspects, strict=True)
    ]
    write_bytes_atomic(out / "aspect_maps.csv", ("\n".join(lines) + "\n").encode())
    if UPRIGHT in faces.maps:  # the upright map where the offline world reads it
        amap = faces.maps[UPRIGHT]
        lines = ["phi_deg,aspect"] + [
            f"{math.degrees(p):.3f},{a}" for p, a in zip(amap.phi, amap.aspects, strict=True)
        ]
        write_bytes_atomic(out / "aspect_map.csv", ("\n".join(lines) + "\n").encode())
    chains = [json.dumps(r, sort_keys=True) for rows in faces.chains.values() for r in rows]
    write_bytes_atomic(out / "lift_chains.jsonl", ("\n".join(chains) + "\n").encode())
    if faces.map_rows:
        lines = [json.dumps(r, sort_keys=True) for r in faces.map_rows]
        write_bytes_atomic(out / "lift_map.jsonl", ("\n".join(lines) + "\n").encode())
    heavy = {
        (r["aspect_from"], r["action"], r["aspect_to"]) for r in faces.mass if r["mass"] >= MASS_MIN
    }
    per_action = {
        a: sum(1 for r in edges if r["action"] == a)
        for a in dict.fromkeys(r["action"] for r in edges)
    }
    summary = dict(
        info,
        actions=["ORBIT", "GRASP", "LIFT", "PLACE"],
        aspects=len(nodes),
        edges=len(edges),
        edges_per_action=per_action,
        edges_mass_min=MASS_MIN,
        edges_of_mass_min=len(heavy),
        edges_of_mass_min_per_action={a: sum(1 for k in heavy if k[1] == a) for a in per_action},
    )
    write_bytes_atomic(out / "summary.json", (json.dumps(summary, indent=2) + "\n").encode())


@dataclass(frozen=True)
class Masses:
    """A lift truth's transition masses: the largest over the faces showing each transition, and
    the resting face of each ORBIT edge."""

    mass: dict[Key, float]
    orbit_face: dict[tuple[str, str], str]

    def heavy(self, minimum: float = MASS_MIN) -> set[Key]:
        return {k for k, m in self.mass.items() if m >= minimum}


def read_masses(truth_dir: Path) -> Masses:
    """The masses of a lift truth (gt_mass); a TruthError if it has none."""
    try:
        table = read_table(Path(truth_dir), "gt_mass", schema=GT_MASS)
    except TableError as exc:
        raise TruthError(f"{truth_dir}: no transition masses ({exc})") from exc
    mass: dict[Key, float] = {}
    orbit_face: dict[tuple[str, str], str] = {}
    for r in table.to_pylist():
        key = (r["aspect_from"], r["action"], r["aspect_to"])
        mass[key] = max(mass.get(key, 0.0), float(r["mass"]))
        if r["action"] == "ORBIT":
            orbit_face[(key[0], key[2])] = r["face"]
    return Masses(mass, orbit_face)
