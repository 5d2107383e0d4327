"""The offline world: the measured ground truth replayed as an environment, for fast rule design.

The ground truth's aspect map and grasp grid become an `env(aspect, action, rho) -> aspect` that
`learn.closed_loop` drives, so a selection rule runs on 100 seeds in seconds: ORBIT moves the
bearing with the simulator's odometry slip, GRASP holds by the view angle off face-on
(`grasp="angle"`, the boundaries `lab grasp-map` shows) or by the nearest grid grasp
(`grasp="grid"`). docs/learner.md, *The offline world*; nothing in the product uses it, and
`python -m analyze offline-agreement` measures how well it predicts the simulator.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from analyze.truth.grasp_model import RARE_HOLD, GraspModel
from analyze.truth.ground_truth import DEFAULT_DIR, TruthError
from analyze.truth.observer import Observer
from atglab.errors import AtgError
from atglab.parts import write_bytes_atomic
from atglab.seeding import Stream, make_rng
from collect.config import WorldConfig

GRASP_TAG = "| grasp"
# The simulator's odometry slip of an ORBIT(theta): normal, std SLIP_PER_RAD |theta|, at least
# SLIP_MIN (rad).
SLIP_PER_RAD = 0.02
SLIP_MIN = 0.01
GRASP_WORLDS = ("angle", "grid")
DEFAULT_GRASP_MODEL = GraspModel()


@dataclass(frozen=True)
class GraspRecord:
    """One executed grid grasp: where from, with what rho, and what perception said after."""

    phi: float  # rad, start viewing angle in the map frame
    aspect_from: str
    rho: tuple[float, float, float]
    aspect_to: str
    aspect_released: str  # "" when the grasp did not hold


@dataclass(frozen=True)
class WorldData:
    phi: np.ndarray  # (N,) evenly spaced viewing angles of the aspect map, rad
    aspects: tuple[str, ...]  # (N,) the aspect seen from each
    grasps: tuple[GraspRecord, ...]
    grasp_low: tuple[float, float, float] = (-0.10, -0.05, -0.08)
    grasp_high: tuple[float, float, float] = (0.10, 0.05, 0.20)

    def __post_init__(self) -> None:
        if len(self.phi) == 0 or len(self.phi) != len(self.aspects):
            raise ValueError("WorldData needs one aspect per map angle, and at least one")

    @property
    def step(self) -> float:
        return 2.0 * math.pi / len(self.phi)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def rare_hold_views(data: WorldData) -> set[str]:
    """The views whose grid grasps held less than RARE_HOLD of the time (the two-face views)."""
    tried: dict[str, int] = {}
    held: dict[str, int] = {}
    for g in data.grasps:
        tried[g.aspect_from] = tried.get(g.aspect_from, 0) + 1
        held[g.aspect_from] = held.get(g.aspect_from, 0) + (g.aspect_to != g.aspect_from)
    return {a for a, n in tried.items() if held[a] < RARE_HOLD * n}


def face_on(data: WorldData) -> float:
    """The angle (map frame, rad) square to one face, from the measurements alone: the views
    where the grid's grasps held at least RARE_HOLD of the time face one side square, so their
    centres are face-on; the cube's four faces are 90 degrees apart (circular mean of 4 phi)."""
    rare = rare_hold_views(data)
    views = dict.fromkeys(g.aspect_from for g in data.grasps)  # in the order first grasped
    faces = [a for a in views if a not in rare]
    if not faces:
        raise ValueError("offline world: no view whose grid grasps hold, so no face-on angle")
    aspects = np.asarray(data.aspects)
    centres = [np.angle(np.exp(1j * data.phi[aspects == a]).mean()) for a in faces]
    return float(np.angle(np.exp(4j * np.asarray(centres)).mean()) / 4.0)


def load(truth_dir: Path) -> WorldData:
    """The offline world's data from a ground-truth folder; TruthError naming the missing file."""
    truth_dir = Path(truth_dir)
    map_path, grid_path = truth_dir / "aspect_map.csv", truth_dir / "grasp_grid.jsonl"
    try:
        lines = map_path.read_text().splitlines()[1:]
    except OSError as exc:
        raise TruthError(f"{map_path}: no aspect map ({exc.strerror})") from exc
    rows = [line.split(",", 1) for line in lines if line]
    phi = np.radians([float(p) for p, _ in rows])
    aspects = tuple(a for _, a in rows)
    grasps: list[GraspRecord] = []
    if grid_path.exists():
        for line in grid_path.read_text().splitlines():
            r = json.loads(line)
            grasps.append(
                GraspRecord(
                    math.radians(r["phi_deg"]),
                    r["aspect_from"],
                    tuple(r["rho"]),
                    r["aspect_to"],
                    r["aspect_released"],
                )
            )
    return WorldData(phi, aspects, tuple(grasps))


def orbit_slip(rng: np.random.Generator, theta: float, per_rad: float, minimum: float) -> float:
    """One draw of an ORBIT(theta)'s slip: normal, std per_rad |theta| and at least `minimum`."""
    return float(rng.normal(0.0, max(minimum, per_rad * abs(theta))))


class OfflineWorld:
    """A stateful env: `reset()` gives the first aspect, `env(aspect, action, rho)` the next."""

    def __init__(
        self,
        data: WorldData,
        seed: int,
        slip_per_rad: float = SLIP_PER_RAD,
        slip_min: float = SLIP_MIN,
        noise: bool = True,
        grasp: str = "angle",
        grasp_model: GraspModel = DEFAULT_GRASP_MODEL,
    ) -> None:
        if grasp not in GRASP_WORLDS:
            raise ValueError(f"offline world: grasp must be one of {', '.join(GRASP_WORLDS)}")
        self.data = data
        self.grasp, self.grasp_model = grasp, grasp_model
        # Face-on is only needed (and only defined) where the angle model decides grasps.
        self._face = face_on(data) if grasp == "angle" and data.grasps else 0.0
        self._rng = make_rng(seed, Stream.OFFLINE)
        self.slip_per_rad, self.slip_min, self.noise = slip_per_rad, slip_min, noise
        self.phi = 0.0
        self.held: GraspRecord | None = None
        self._width = np.asarray(data.grasp_high) - np.asarray(data.grasp_low)
        by_aspect: dict[str, list[GraspRecord]] = {}
        for g in data.grasps:
            by_aspect.setdefault(g.aspect_from, []).append(g)
        self._grasps = {a: (gs, np.array([g.phi for g in gs])) for a, gs in by_aspect.items()}

    def aspect_at(self, phi: float) -> str:
        """The map's aspect at viewing angle phi (nearest map angle)."""
        index = int(round(_wrap(phi - float(self.data.phi[0])) / self.data.step))
        return self.data.aspects[index % len(self.data.aspects)]

    def observe(self) -> str:
        if self.held is not None:
            return self.held.aspect_to
        return self.aspect_at(self.phi)

    def reset(self) -> str:
        self.phi = float(self._rng.uniform(-math.pi, math.pi))
        self.held = None
        return self.observe()

    def orbit_outcome(self, phi: float, theta: float) -> tuple[float, str]:
        """Where ORBIT(theta) from phi ends (with slip if noisy) and the aspect seen there."""
        slip = orbit_slip(self._rng, theta, self.slip_per_rad, self.slip_min) if self.noise else 0.0
        end = _wrap(phi + theta + slip)
        return end, self.aspect_at(end)

    def off_face_deg(self, phi: float) -> float:
        """The view angle off the nearest face-on, degrees, in [-45, 45)."""
        quarter = math.pi / 2.0
        return math.degrees((phi - self._face + quarter / 2.0) % quarter - quarter / 2.0)

    def grasp_record(self, aspect: str, phi: float, rho: np.ndarray) -> GraspRecord | None:
        """What a GRASP(rho) from `aspect` at phi does: by the angle model, or (grid) the
        measured grid grasp nearest to (phi, rho) among those started from `aspect`."""
        if self.grasp == "angle":
            if aspect not in self._grasps:
                return None  # a view the ground truth never grasped from
            rho = np.asarray(rho, dtype=float)
            if self.grasp_model.holds(self.off_face_deg(phi), rho):
                return GraspRecord(phi, aspect, tuple(rho), f"{aspect} {GRASP_TAG}", aspect)
            return GraspRecord(phi, aspect, tuple(rho), aspect, "")
        found = self._grasps.get(aspect)
        if found is None:
            return None
        records, phis = found
        gap = np.abs(np.angle(np.exp(1j * (phis - phi))))
        near = np.flatnonzero(gap <= gap.min() + 1e-9)  # the grid's start pose nearest in phi
        pts = np.array([records[i].rho for i in near])
        dist = np.linalg.norm((pts - np.asarray(rho)) / self._width, axis=1)
        return records[int(near[int(np.argmin(dist))])]

    def __call__(self, aspect: str, action: str, rho: np.ndarray) -> str:
        rho = np.asarray(rho, dtype=float).reshape(-1)
        if action == "ORBIT":
            if self.held is not None:
                raise ValueError("offline world: ORBIT while grasping")
            self.phi, seen = self.orbit_outcome(self.phi, float(rho[0]))
            return seen
        if action == "GRASP":
            if self.held is not None:
                raise ValueError("offline world: GRASP while grasping")
            record = self.grasp_record(self.observe(), self.phi, rho)
            if record is not None and record.aspect_released:
                self.held = record
                return record.aspect_to
            return self.observe() if record is None else record.aspect_to
        if action == "RELEASE":
            if self.held is None:
                raise ValueError("offline world: RELEASE without a grasp")
            released, self.held = self.held.aspect_released, None
            return released
        raise ValueError(f"offline world: unknown action {action!r}")


# ---------------------------------------------------------------- agreement with the simulator
@dataclass(frozen=True)
class Agreement:
    orbits: int
    orbit_agree: float  # the simulator's aspect == the map's at the commanded phi + theta
    orbit_agree_actual: float  # ... == the map's at the phi the base actually reached
    grasps: int
    grasp_agree: float  # the simulator's GRASP outcome == the nearest grid grasp's
    release_agree: float  # after a valid grasp in both: the RELEASE outcomes agree


def simulate_draw(
    seed: int, orbits: int, grasps: int, progress: bool = False, draw: int = 0
) -> dict[str, list[dict]]:
    """Execute seeded ORBITs and GRASPs on the simulator, noise on (as in a trial), and record
    what perception reported: the measurements `score` compares with an offline world.

    The simulator world uses the ground truth's own seed, so the cube stands where the aspect map
    was measured and viewing angles mean the same in both. ORBIT: uniform theta from wherever the
    last action left the robot. GRASP: from a uniform start angle (reached by an ORBIT), a uniform
    rho in the box, released again if it held. `draw` 0 is the draw the ground truth's grid was
    designed on (docs/learner.md); others are fresh draws of the same protocol.
    """
    config = WorldConfig()  # noise on: the trials' world
    observer = Observer(seed, config=config)
    path = (1,) if draw == 0 else (1, draw)  # draw 0 keeps the stream the figures were taken on
    rng = make_rng(seed, Stream.OFFLINE, *path)
    observer.act("ORBIT", (0.0,))
    out: dict[str, list[dict]] = {"orbits": [], "grasps": []}
    for _ in tqdm(range(orbits), desc="orbits", disable=not progress):
        theta = float(rng.uniform(-math.pi, math.pi))
        phi = observer.phi()
        seen = observer.act("ORBIT", (theta,)).aspect
        out["orbits"].append({"phi": phi, "theta": theta, "reached": observer.phi(), "seen": seen})
    low, high = np.asarray(config.grasp_low), np.asarray(config.grasp_high)
    for _ in tqdm(range(grasps), desc="grasps", disable=not progress):
        target = float(rng.uniform(-math.pi, math.pi))
        s = observer.act("ORBIT", (_wrap(target - observer.phi()),)).aspect
        phi = observer.phi()
        rho = low + rng.random(3) * (high - low)
        s2 = observer.act("GRASP", rho).aspect
        released = ""
        if observer.world.grasping:
            released = observer.act("RELEASE", ()).aspect
        grasp = {"phi": phi, "aspect_from": s, "rho": rho.tolist(), "aspect_to": s2}
        out["grasps"].append(grasp | {"released": released})
    observer.close()
    return out


def score(
    data: WorldData, seed: int, measured: dict[str, list[dict]], grasp: str = "angle"
) -> Agreement:
    """How often the offline world's noise-free prediction matches what the simulator did."""
    offline = OfflineWorld(data, seed, noise=False, grasp=grasp)
    orbits, grasps = measured["orbits"], measured["grasps"]
    hit = sum(o["seen"] == offline.aspect_at(o["phi"] + o["theta"]) for o in orbits)
    hit_actual = sum(o["seen"] == offline.aspect_at(o["reached"]) for o in orbits)
    g_hit = r_hit = r_total = 0
    for g in grasps:
        record = offline.grasp_record(g["aspect_from"], g["phi"], np.asarray(g["rho"]))
        predicted = record.aspect_to if record is not None else g["aspect_from"]
        g_hit += g["aspect_to"] == predicted
        if g["released"] and record is not None and record.aspect_released:
            r_total += 1
            r_hit += g["released"] == record.aspect_released
    n, k = len(orbits), len(grasps)
    return Agreement(
        n,
        hit / n if n else math.nan,
        hit_actual / n if n else math.nan,
        k,
        g_hit / k if k else math.nan,
        r_hit / r_total if r_total else math.nan,
    )


def add_command(subparsers) -> None:
    parser = subparsers.add_parser(
        "offline-agreement",
        help="how often the offline world predicts the simulator",
        description="Execute seeded ORBITs and GRASPs on the simulator and compare with the "
        "offline world built from the ground truth.",
    )
    parser.add_argument(
        "--truth", type=Path, default=DEFAULT_DIR, help="ground-truth folder (analyze ground-truth)"
    )
    parser.add_argument("--seed", type=int, default=0, help="the ground truth's world seed")
    parser.add_argument("--orbits", type=int, default=100, help="seeded ORBITs to execute")
    parser.add_argument("--grasps", type=int, default=50, help="seeded GRASPs to execute")
    parser.add_argument(
        "--draw",
        type=int,
        default=0,
        help="which seeded draw of orbits and grasps: 0 is the one the grid was designed on, "
        "1, 2, ... fresh ones",
    )
    parser.add_argument(
        "--record", type=Path, default=None, help="also write the simulator's outcomes here (JSON)"
    )
    parser.add_argument(
        "--replay",
        type=Path,
        default=None,
        help="score outcomes written by --record instead of running the simulator",
    )
    parser.add_argument(
        "--grasp-world",
        choices=GRASP_WORLDS,
        default="angle",
        help="how the offline world decides a GRASP: the view angle model or the nearest "
        "grid grasp",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.set_defaults(run=_run_agreement)


def _run_agreement(args) -> int:
    if args.seed < 0 or args.orbits < 0 or args.grasps < 0 or args.draw < 0:
        raise AtgError("--seed, --orbits, --grasps and --draw must be >= 0")
    # A TruthError is an AtgError: the dispatcher makes it one line and exit 2.
    data = load(args.truth)  # a missing truth fails before any simulation
    if args.replay is not None:
        try:
            measured = json.loads(args.replay.read_text())
            if not (isinstance(measured, dict) and {"orbits", "grasps"} <= measured.keys()):
                raise ValueError("no 'orbits' and 'grasps'")
        except (OSError, ValueError) as exc:
            raise AtgError(f"--replay {args.replay}: not a file --record wrote ({exc})") from None
    else:
        measured = simulate_draw(args.seed, args.orbits, args.grasps, not args.quiet, args.draw)
        if args.record is not None:
            write_bytes_atomic(args.record, (json.dumps(measured) + "\n").encode())
    result = score(data, args.seed, measured, args.grasp_world)
    print(json.dumps(dataclasses.asdict(result), indent=2))
    return 0
