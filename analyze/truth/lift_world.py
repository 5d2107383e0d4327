"""The offline world with LIFT and PLACE: the lift ground truth replayed as an environment.

The state is the face on top, the viewing angle phi in that face's map frame and the chain
grasp that holds (if any). ORBIT moves phi with the simulator's odometry slip and answers with
the face's aspect map; GRASP holds by the view-angle model (analyze.truth.grasp_model, as the
upright offline world); RELEASE and LIFT answer as the held chain grasp with the same grasp
aspect nearest in start angle, then rho, did; PLACE as the lifted chain grasp nearest so did at
the psi grid point nearest psi clipped to the arms' reach; from a single-face view the chains are
the lift map's turned to it (analyze.truth.lift_map). These are the lift truth's own
predictions of fresh simulator actions (analyze.truth.lift_validate), so their measured
agreement is this world's (docs/results.md, *Ground truth with LIFT and PLACE*). After a PLACE
the robot stands where it stood (the retreat goes back to the pre-grasp base pose): phi becomes
the angle nearest it at which the new face's map shows the aspect the chain saw, the one part of
the state no measurement gives. Designs are chosen here; claims come from the simulator.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from analyze.truth.aspect_map import AspectMap
from analyze.truth.grasp_model import GraspRule
from analyze.truth.ground_truth import TruthError
from analyze.truth.lift_map import predictive_rows
from analyze.truth.lift_validate import nearest
from analyze.truth.offline_world import SLIP_MIN, SLIP_PER_RAD, orbit_slip
from analyze.truth.resting import UPRIGHT
from atglab.angles import wrap_scalar
from atglab.objects import DEFAULT_OBJECT
from atglab.seeding import Stream, make_rng
from collect.config import LiftConfig


@dataclass(frozen=True)
class LiftData:
    """A lift truth's aspect map and chains per resting face, and its lift map's rows."""

    maps: dict[str, AspectMap]
    chains: dict[str, list[dict]]
    lift_map: list[dict] = field(default_factory=list)
    obj: str = DEFAULT_OBJECT

    @cached_property
    def rules(self) -> dict[str, GraspRule]:
        """Per face, GRASP by the view-angle model from its chains."""
        return {face: GraspRule.of(rows) for face, rows in self.chains.items()}

    @cached_property
    def outcomes(self) -> dict[str, list[dict]]:
        """Per face, the rows its RELEASE, LIFT and PLACE outcomes come from: a single-face
        view's from the lift map turned to it, any other view's from its chains (turned once
        per truth: every world of a study shares them)."""
        return {
            face: predictive_rows(rows, self.lift_map, self.rules[face].face_on, self.obj)
            for face, rows in self.chains.items()
        }


def load_lift(truth_dir: Path) -> LiftData:
    """The maps and chains of a lift truth folder; TruthError naming the missing file."""
    truth_dir = Path(truth_dir)
    maps_path, chains_path = truth_dir / "aspect_maps.csv", truth_dir / "lift_chains.jsonl"
    try:
        map_lines = maps_path.read_text().splitlines()[1:]
        chain_lines = chains_path.read_text().splitlines()
    except OSError as exc:
        raise TruthError(f"{exc.filename}: not a lift truth ({exc.strerror})") from exc
    angles: dict[str, list[tuple[float, str]]] = {}
    for line in map_lines:
        if line:
            face, phi, aspect = line.split(",", 2)
            angles.setdefault(face, []).append((math.radians(float(phi)), aspect))
    maps = {
        face: AspectMap(np.array([p for p, _ in rows]), [a for _, a in rows])
        for face, rows in angles.items()
    }
    chains: dict[str, list[dict]] = {face: [] for face in maps}
    for line in chain_lines:
        if line:
            row = json.loads(line)
            chains.setdefault(row["face"], []).append(row)
    map_path = truth_dir / "lift_map.jsonl"
    lift_map = (
        [json.loads(line) for line in map_path.read_text().splitlines() if line]
        if map_path.exists()
        else []
    )
    try:
        obj = json.loads((truth_dir / "summary.json").read_text()).get("object", DEFAULT_OBJECT)
    except (OSError, ValueError, AttributeError):
        obj = DEFAULT_OBJECT
    return LiftData(maps, chains, lift_map, obj)


class LiftWorld:
    """A stateful env: `reset()` gives the first aspect, `env(aspect, action, rho)` the next."""

    def __init__(
        self,
        data: LiftData,
        seed: int,
        slip_per_rad: float = SLIP_PER_RAD,
        slip_min: float = SLIP_MIN,
        noise: bool = True,
    ) -> None:
        self.data = data
        self._rules = data.rules
        self._rows = data.outcomes
        self._lift = LiftConfig()
        self._rng = make_rng(seed, Stream.OFFLINE)
        self.slip_per_rad, self.slip_min, self.noise = slip_per_rad, slip_min, noise
        self.face, self.phi = UPRIGHT, 0.0
        self.held: dict | None = None  # the chain grasp that holds
        self.rho = np.zeros(3)  # the held grasp's rho
        self.aspect = ""
        self.lifted = False

    def hands(self) -> tuple[bool, bool]:
        """(grasping, lifted): what the world offers next, whatever the aspect shows (the
        simulator once perceived a lifted cube without its load: the map's `ARtag:4`)."""
        return self.held is not None, self.lifted

    def aspect_at(self, face: str, phi: float) -> str:
        """Face `face`'s map aspect at viewing angle phi (nearest map angle)."""
        amap = self.data.maps[face]
        index = int(round(wrap_scalar(phi - float(amap.phi[0])) / amap.step))
        return amap.aspects[index % len(amap.aspects)]

    def reset(self) -> str:
        """The cube upright, the robot at a uniform angle (the simulator's cube yaw is uniform)."""
        self.face, self.phi = UPRIGHT, float(self._rng.uniform(-math.pi, math.pi))
        self.held, self.lifted = None, False
        self.aspect = self.aspect_at(self.face, self.phi)
        return self.aspect

    def __call__(self, aspect: str, action: str, rho: np.ndarray) -> str:
        rho = np.asarray(rho, dtype=float).reshape(-1)
        if action == "ORBIT":
            self._check(self.held is None, action)
            theta = float(rho[0])
            slip = 0.0
            if self.noise:
                slip = orbit_slip(self._rng, theta, self.slip_per_rad, self.slip_min)
            self.phi = wrap_scalar(self.phi + theta + slip)
            self.aspect = self.aspect_at(self.face, self.phi)
        elif action == "GRASP":
            self._check(self.held is None, action)
            self._grasp(rho)
        elif action == "RELEASE":
            self._check(self.held is not None and not self.lifted, action)
            assert self.held is not None
            self.aspect, self.held = self.held["aspect_released"], None
        elif action == "LIFT":
            self._check(self.held is not None and not self.lifted, action)
            assert self.held is not None
            self.aspect = self.held["aspect_lifted"]
            self.lifted = bool(self.held["lifted"])
            if not self.lifted:  # the lift slipped: the cube is back on the floor, let go
                self.held = None
        elif action == "PLACE":
            self._check(self.lifted, action)
            self._place(float(rho[0]))
        else:
            raise ValueError(f"offline lift world: unknown action {action!r}")
        return self.aspect

    def _check(self, ok: bool, action: str) -> None:
        if not ok:
            raise ValueError(f"offline lift world: {action} is not available in this state")

    def _grasp(self, rho: np.ndarray) -> None:
        """Held by the view-angle model, with the held chain grasp nearest (phi, rho) that has
        the grasp aspect the view's chains show; a view whose chains never held fails."""
        view, rows = self.aspect, self._rows[self.face]
        predicted = self._rules[self.face].predict(view, self.phi, rho)
        if predicted == view:
            return
        keep = lambda r: r["aspect_to"] == predicted and bool(r["aspect_released"])  # noqa: E731
        row = nearest(rows, keep, self.phi, rho)
        if row:
            self.held, self.rho, self.aspect = row, rho, predicted

    def _place(self, psi: float) -> None:
        assert self.held is not None
        lifted_aspect, rows = self.aspect, self._rows[self.face]
        keep = lambda r: r["aspect_lifted"] == lifted_aspect and r["lifted"]  # noqa: E731
        row = nearest(rows, keep, self.phi, self.rho) or self.held
        turn = self._lift.turn(psi)  # as the world clips it
        outcome = min(row["places"], key=lambda p: abs(p["psi"] - turn))
        self.held, self.lifted = None, False
        self.face, self.aspect = outcome["face"], outcome["aspect"]
        self.phi = self._nearest_showing(self.face, self.aspect, self.phi)

    def _nearest_showing(self, face: str, aspect: str, phi: float) -> float:
        """The map angle of `face` nearest phi at which the map shows `aspect` (phi if none)."""
        amap = self.data.maps[face]
        showing = amap.phi[[a == aspect for a in amap.aspects]]
        if not len(showing):
            return phi
        gaps = np.abs(np.angle(np.exp(1j * (showing - phi))))
        return float(showing[int(np.argmin(gaps))])
