"""The lift map: LIFT and PLACE outcomes over a fine rho grid, measured once from one single-face
view and carried to every other single-face view of the cube by its symmetry.

A lifted cube swings in the hands by where they took it: far off the face's centre one tag
leaves the view, and where the set-down cube lands changes with it. These outcomes change over
1-2 cm of x and z (docs/results.md, *Ground truth with LIFT and PLACE*), finer than the chains'
3 x 3 x 3 grid. The map runs the chain (GRASP, RELEASE, LIFT, PLACE over the psi grid) on the
upright cube from a few view angles about face-on of one single-face view, over x and z at y = 0
(y changes no outcome there but at the edge of a boundary). A cube with a tag on every face looks
the same from each of its 24 single-face views up to which tag is where: the rotation taking
the map's (front, top) tags to a view's turns every tag and face of the map's outcomes into that
view's. The truth predicts LIFT and PLACE from a single-face view with these rows
(analyze.truth.lift_validate, analyze.truth.lift_world); its masses stay the chains'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from analyze.truth.lift_grid import Chains
from analyze.truth.resting import UPRIGHT, PsiPoint
from atglab.objects import DEFAULT_OBJECT, FACES, get_object
from collect.config import WorldConfig
from transform import MODALITY_SEPARATOR
from use.goals import parse_aspect

DELTAS_DEG = (-6.0, 0.0, 6.0)  # view angles off face-on the map starts from (holds end at 9.5)


def map_rhos(grid: tuple[int, int]) -> list[tuple[float, float, float]]:
    """`grid` = (x points, z points) evenly over the grasp box, y at the box's middle."""
    box = WorldConfig()
    xs = np.linspace(box.grasp_low[0], box.grasp_high[0], grid[0])
    zs = np.linspace(box.grasp_low[2], box.grasp_high[2], grid[1])
    y = (box.grasp_low[1] + box.grasp_high[1]) / 2
    return [(round(float(x), 6), y, round(float(z), 6)) for x in xs for z in zs]


def map_rows(
    seed: int,
    face_on: float,
    grid: tuple[int, int],
    psis: list[PsiPoint],
    progress: bool,
    obj: str = DEFAULT_OBJECT,
) -> list[dict]:
    """The map's chains on the upright object, from face-on (rad, the upright chains' GraspRule)
    and DELTAS_DEG about it, each row with `delta_deg`."""
    rhos = map_rhos(grid)
    chains = Chains(seed, UPRIGHT, psis, progress, len(DELTAS_DEG) * len(rhos), obj)
    rows = []
    try:
        for delta in DELTAS_DEG:
            before = len(chains.rows)
            chains.from_start(face_on + math.radians(delta), 0.0, rhos)
            rows += [dict(r, delta_deg=delta) for r in chains.rows[before:]]
    finally:
        chains.close()
    return rows


def symmetric(obj: str) -> bool:
    """Whether `obj` looks alike from every single-face view: a cube with a tag on each face."""
    spec = get_object(obj)
    return len(set(spec.half)) == 1 and len(spec.tags) == len(FACES)


@dataclass(frozen=True)
class Relabel:
    """The cube's rotation taking the map view's (front, top) tags to another view's, acting on
    tag ids and face names."""

    tags: dict[int, int]
    faces: dict[str, str]

    @classmethod
    def between(cls, obj: str, source: tuple[int, int], target: tuple[int, int]) -> Relabel:
        normals = {k: np.array(n, float) for k, n in get_object(obj).tag_normals().items()}
        faces = {f: np.array(n, float) for f, n in FACES.items()}

        def frame(front: int, top: int) -> np.ndarray:
            f, t = normals[front], normals[top]
            return np.stack([f, t, np.cross(f, t)], axis=1)

        turn = frame(*target) @ np.linalg.inv(frame(*source))
        return cls(
            {k: _nearest(turn @ n, normals) for k, n in normals.items()},
            {f: _nearest(turn @ n, faces) for f, n in faces.items()},
        )

    def aspect(self, aspect: str) -> str:
        """The aspect with each tag turned; the touch part as it is."""
        if not aspect or parse_aspect(aspect) is None:
            return aspect
        visual, separator, touch = aspect.partition(MODALITY_SEPARATOR)
        turned = " ".join(
            f"ARtag:{self.tags[int(token.partition(':')[2])]}" for token in visual.split()
        )
        return turned + separator + touch

    def row(self, row: dict, phi_deg: float) -> dict:
        """A map row as the chain it stands for from the turned view, started at phi_deg."""
        out = dict(row, phi_deg=phi_deg)
        for key in ("aspect_from", "aspect_to", "aspect_released", "aspect_lifted"):
            out[key] = self.aspect(row[key])
        out["places"] = [
            dict(p, aspect=self.aspect(p["aspect"]), face=self.faces[p["face"]])
            for p in row["places"]
        ]
        return out


def _nearest(vector: np.ndarray, options: dict[Any, np.ndarray]) -> Any:
    """The key of `options` whose vector is nearest `vector`."""
    return min(options, key=lambda k: float(np.linalg.norm(options[k] - vector)))


def single_face(aspect: str) -> tuple[int, int] | None:
    """(front, top) tags of a single-face view's aspect, None for any other aspect."""
    parsed = parse_aspect(aspect)
    if parsed is None or parsed.held or len(parsed.tags) != 2:
        return None
    return parsed.tags[0], parsed.tags[1]


def predictive_rows(
    chains: list[dict], rows: list[dict], face_on: float, obj: str = DEFAULT_OBJECT
) -> list[dict]:
    """A face's chains with each single-face view's replaced by the map's rows turned to it,
    started at the view's face-on (face_on + k quarter turns, its GraspRule's) plus the row's
    delta and sharing the view's weight; the chains as they are without map rows or for an
    object the map does not fit."""
    source = single_face(rows[0]["aspect_from"]) if rows else None
    if source is None or not symmetric(obj):
        return chains
    out = []
    # (front, top) of each single-face view -> (its first chain's start, its chains' weight)
    views: dict[tuple[int, int], tuple[float, float]] = {}
    for r in chains:
        view = single_face(r["aspect_from"])
        if view is None:
            out.append(r)
        else:
            start, weight = views.get(view, (math.radians(r["phi_deg"]), 0.0))
            views[view] = (start, weight + r["weight"])
    for view, (start, weight) in views.items():
        quarter = round((start - face_on) / (math.pi / 2))
        centre = math.degrees(face_on + quarter * math.pi / 2)
        turn = Relabel.between(obj, source, view)
        out += [
            dict(turn.row(r, round(centre + r["delta_deg"], 6)), weight=weight / len(rows))
            for r in rows
        ]
    return out
