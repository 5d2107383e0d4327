"""Whether a GRASP holds, from the view angle off face-on and rho: the boundaries the simulator
shows in `python -m lab grasp-map` (the offline world's GRASP; the lift truth's hold masses and
its validation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from analyze.truth.aspect_map import AspectMap
from collect.config import WorldConfig

RARE_HOLD = 0.1  # a view whose grid grasps hold less often than this has a "rare" hold


@dataclass(frozen=True)
class GraspModel:
    """Whether a GRASP holds, from the view angle off face-on and rho (x, y, z).

    Each boundary is the midpoint between the last value that held and the first that failed in
    `python -m lab grasp-map` (noise off, true centre, world seed 0; docs/world.md, measured
    over delta 0-13 and 42.5-45 degrees, x -0.08..0.08, z -0.08..0.20):
    face-on every x held up to 9 degrees and z 0.15, failed from 10 degrees (4 of 30 held) or
    z 0.16; corner-on |x| <= 0.01 held at 44.5 degrees up to z 0.12, failed at 43.5 degrees
    (1 of 28), at |x| 0.015 and at z 0.16. y never mattered.
    """

    face_deg: float = 9.5
    face_top: float = 0.155
    corner_deg: float = 1.0
    corner_x: float = 0.0125
    corner_top: float = 0.14

    def holds(self, off_deg: float, rho: np.ndarray) -> bool:
        """`off_deg`: the view angle off the nearest face-on, degrees (0 face-on, 45 corner-on)."""
        x, z = abs(float(rho[0])), float(rho[2])
        off = abs(off_deg)
        if off <= self.face_deg:
            return z <= self.face_top
        return off >= 45.0 - self.corner_deg and x <= self.corner_x and z <= self.corner_top


@dataclass(frozen=True)
class GraspRule:
    """GRASP on one face by the view-angle model: face-on (rad), from the face's chains (the
    views whose chain grasps hold at least RARE_HOLD of the time face one side square, as the
    offline world finds it), and each view's grasp aspect (the one its chains show most)."""

    face_on: float
    held_aspect: dict[str, str]
    model: GraspModel = field(default_factory=GraspModel)

    @classmethod
    def of(cls, rows: list[dict]) -> GraspRule:
        tried: dict[str, list[dict]] = {}
        for r in rows:
            tried.setdefault(r["aspect_from"], []).append(r)
        held_aspect, square = {}, []
        for view, group in tried.items():
            held = [r["aspect_to"] for r in group if r["aspect_released"]]
            if held:
                held_aspect[view] = max(set(held), key=held.count)
            if len(held) >= RARE_HOLD * len(group):
                square += [math.radians(r["phi_deg"]) for r in group]
        face_on = float(np.angle(np.exp(4j * np.array(square)).mean()) / 4.0) if square else 0.0
        return cls(face_on, held_aspect)

    def off_deg(self, phi: float) -> float:
        """The view angle off the nearest face-on, degrees, in [-45, 45)."""
        quarter = math.pi / 2
        return math.degrees((phi - self.face_on + quarter / 2) % quarter - quarter / 2)

    def predict(self, view: str, phi: float, rho: np.ndarray) -> str:
        """The aspect a GRASP(rho) from `view` at phi ends in."""
        if self.model.holds(self.off_deg(phi), rho):
            return self.held_aspect.get(view, f"{view} | grasp")
        return view


def hold_probability(
    amap: AspectMap, rule: GraspRule, steps: tuple[int, int] = (41, 57)
) -> dict[str, float]:
    """Aspect -> how often a GRASP holds from a uniform view in its region with rho uniform in
    the grasp box, by the model: over the map's angles in the region and a grid of `steps` x and
    z values over the box (y never matters)."""
    box = WorldConfig()
    xs = np.linspace(box.grasp_low[0], box.grasp_high[0], steps[0])
    zs = np.linspace(box.grasp_low[2], box.grasp_high[2], steps[1])
    out: dict[str, float] = {}
    for view in dict.fromkeys(amap.aspects):
        phis = amap.phi[[a == view for a in amap.aspects]]
        held = [
            rule.model.holds(rule.off_deg(float(p)), np.array([x, 0.0, z]))
            for p in phis
            for x in xs
            for z in zs
        ]
        out[view] = float(np.mean(held))
    return out
