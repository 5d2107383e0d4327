"""The lift ground truth's chains: on the object resting on one face, GRASP over the rho grid from
start poses spread over each aspect's region, and after every grasp that held its RELEASE, its
LIFT and, after every lift that held, PLACE at each point of the psi grid, each from exactly the
state the chain reached (world and perception restored). analyze.truth.lift_truth makes the
edges and their probability mass from these rows.
"""

from __future__ import annotations

import math

import numpy as np
from tqdm import tqdm

from analyze.truth.aspect_map import AspectMap, regions
from analyze.truth.observer import Observer
from analyze.truth.resting import PsiPoint, face_on_top
from atglab.angles import wrap_scalar
from atglab.objects import DEFAULT_OBJECT


def start_design(amap: AspectMap, starts_per_aspect: int) -> list[tuple[float, float]]:
    """(start angle rad, its share of the uniform view distribution): each region's centre and
    +/- a third of its width (the GRASP truth's starts), a region's width split among them."""
    out = []
    for width, centre in regions(amap).values():
        offsets = (
            np.linspace(-width / 3, width / 3, starts_per_aspect)
            if starts_per_aspect > 1
            else np.zeros(1)
        )
        share = width / 360.0 / len(offsets)
        out += [(math.radians(centre + o), share) for o in offsets]
    return out


class Chains:
    """GRASP -> (RELEASE | LIFT -> PLACE(psi)...) chains on one noise-free world, the object
    resting on `face`, every chain from exactly the pose its start angle reached."""

    def __init__(
        self,
        seed: int,
        face: str,
        psis: list[PsiPoint],
        progress: bool,
        total: int,
        obj: str = DEFAULT_OBJECT,
    ) -> None:
        self.face, self.psis = face, psis
        self.observer = Observer(seed, obj, face=face)
        self.observer.execute("ORBIT", (0.0,))
        self.rows: list[dict] = []
        self.bar = tqdm(
            total=total, desc=f"lift chains {face} up", disable=not progress, unit="grasp"
        )

    def from_start(self, phi: float, share: float, rhos: list[tuple]) -> None:
        """Orbit to phi, then a chain for each rho from exactly that pose."""
        observer = self.observer
        observer.execute("ORBIT", (wrap_scalar(phi - observer.phi()),))
        observer.start()
        start_phi = observer.phi()
        state = observer.world.get_state()
        for rho in rhos:
            observer.world.set_state(state)
            observer.start()
            self.rows.append(self.chain(start_phi, rho, share / len(rhos)))
            self.bar.update(1)

    def chain(self, start_phi: float, rho: tuple, weight: float) -> dict:
        """One grasp from the pose the observer is at, and what follows it if it held."""
        observer, world = self.observer, self.observer.world
        row: dict = {
            "face": self.face,
            "phi_deg": round(math.degrees(start_phi), 6),
            "weight": weight,
            "aspect_from": observer.aspect,
            "rho": [float(v) for v in rho],
            "aspect_to": observer.act("GRASP", rho).aspect,
            "aspect_released": "",
            "aspect_lifted": "",
            "lifted": False,
            "places": [],
        }
        if not world.grasping:
            return row
        held = observer.snapshot()
        row["aspect_released"] = observer.act("RELEASE", ()).aspect
        observer.resume(held)
        row["aspect_lifted"] = observer.act("LIFT", ()).aspect
        row["lifted"] = bool(world.lifted)
        if not world.lifted:
            return row
        up = observer.snapshot()
        for point in self.psis:
            observer.resume(up)
            aspect = observer.act("PLACE", (point.psi,)).aspect
            row["places"].append({"psi": point.psi, "aspect": aspect, "face": face_on_top(world)})
        return row

    def close(self) -> None:
        self.bar.close()
        self.observer.close()


def chain_rows(
    amap: AspectMap,
    seed: int,
    face: str,
    rhos: list[tuple],
    starts_per_aspect: int,
    psis: list[PsiPoint],
    progress: bool,
    obj: str = DEFAULT_OBJECT,
) -> list[dict]:
    """Every chain of one resting face, in the order executed."""
    design = start_design(amap, starts_per_aspect)
    chains = Chains(seed, face, psis, progress, len(design) * len(rhos), obj)
    try:
        for phi, share in design:
            chains.from_start(phi, share, rhos)
    finally:
        chains.close()
    return chains.rows
