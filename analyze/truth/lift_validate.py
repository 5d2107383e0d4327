"""The lift ground truth checked against the simulator: fresh seeded chains GRASP -> RELEASE /
LIFT -> PLACE, each from a uniform view with rho uniform in the grasp box and psi uniform on
[-pi, pi], executed for real on each resting face (noise off, the truth's world seed).

What the truth predicts for an executed action: GRASP, held or not by the view angle off face-on
and rho (analyze.truth.grasp_model, the offline world's rule; face-on from the face's chains: the
views whose chain grasps hold at least RARE_HOLD of the time face one side square), a hold giving
the grasp aspect the view's chains show most; RELEASE and LIFT, the outcome of the held chain
grasp with the same grasp aspect nearest in start angle, then in rho (box-normalised); PLACE,
that of the lifted chain grasp with the same lifted aspect nearest so, at the psi grid point
nearest psi clipped to the arms' reach. From a single-face view the chains are the lift map's
(analyze.truth.lift_map) where the truth has one. Also counted: whether the executed transition
is one of the truth's at all.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from analyze.truth.grasp_model import GraspRule
from analyze.truth.lift_edges import Key
from analyze.truth.observer import Observer
from analyze.truth.resting import RESTING_FACES
from atglab.angles import wrap_scalar
from atglab.objects import DEFAULT_OBJECT
from atglab.seeding import Stream, make_rng
from collect.config import LiftConfig, WorldConfig

ACTIONS = ("GRASP", "RELEASE", "LIFT", "PLACE")


@dataclass
class Tally:
    """Per action: executed, predicted by the truth, and found among the truth's transitions."""

    executed: dict[str, int] = field(default_factory=lambda: dict.fromkeys(ACTIONS, 0))
    predicted: dict[str, int] = field(default_factory=lambda: dict.fromkeys(ACTIONS, 0))
    known: dict[str, int] = field(default_factory=lambda: dict.fromkeys(ACTIONS, 0))
    misses: list[list[str]] = field(default_factory=list)

    def add(self, key: Key, prediction: str | None, truth: set[Key]) -> None:
        action = key[1]
        self.executed[action] += 1
        self.predicted[action] += prediction == key[2]
        self.known[action] += key in truth
        if prediction != key[2]:
            self.misses.append([*key, prediction or ""])

    def summary(self) -> dict:
        done = sum(self.executed.values())
        return {
            "executed": self.executed,
            "predicted": self.predicted,
            "in_truth": self.known,
            "agreement": sum(self.predicted.values()) / done if done else None,
            "in_truth_fraction": sum(self.known.values()) / done if done else None,
            "misses": self.misses,
        }


def nearest(rows: list[dict], keep: Callable[[dict], bool], phi: float, rho: np.ndarray) -> dict:
    """The row `keep` admits nearest in start angle, then in box-normalised rho; {} if none."""
    box = WorldConfig()
    span = np.array(box.grasp_high) - np.array(box.grasp_low)
    candidates = [r for r in rows if keep(r)]
    if not candidates:
        return {}

    def distance(r: dict) -> tuple[float, float]:
        dphi = abs(wrap_scalar(math.radians(r["phi_deg"]) - phi))
        return round(dphi, 6), float(np.linalg.norm((np.array(r["rho"]) - rho) / span))

    return min(candidates, key=distance)


def place_prediction(row: dict, psi: float, lift: LiftConfig) -> str | None:
    """A lifted chain's PLACE outcome at the grid point nearest psi as the world clips it."""
    if not row.get("places"):
        return None
    turn = lift.turn(psi)
    return min(row["places"], key=lambda p: abs(p["psi"] - turn))["aspect"]


def validate_chains(
    chains: dict[str, list[dict]],
    truth: set[Key],
    seed: int,
    per_face: int,
    progress: bool,
    obj: str = DEFAULT_OBJECT,
    outcomes: dict[str, list[dict]] | None = None,
) -> dict:
    """`per_face` fresh chains on each face of `chains` (face -> its chain rows); RELEASE, LIFT
    and PLACE predicted from `outcomes`' rows of the face (the truth's, with the lift map turned
    to each single-face view: analyze.truth.lift_map.predictive_rows), else from its chains."""
    tally = Tally()
    bar = tqdm(total=per_face * len(chains), desc="validate chains", disable=not progress)
    for face, rows in chains.items():
        rng = make_rng(seed, Stream.LIFT_TRUTH, RESTING_FACES.index(face))
        observer = Observer(seed, obj, face=face)
        observer.execute("ORBIT", (0.0,))
        fresh = observer.snapshot()
        rule = GraspRule.of(rows)
        predict = outcomes[face] if outcomes else rows
        for _ in range(per_face):
            observer.resume(fresh)
            _one_chain(observer, predict, rule, rng, tally, truth)
            bar.update(1)
        observer.close()
    bar.close()
    return tally.summary()


def _one_chain(
    observer: Observer,
    rows: list[dict],
    rule: GraspRule,
    rng: np.random.Generator,
    tally: Tally,
    truth: set[Key],
) -> None:
    """GRASP from a uniform view, then RELEASE, LIFT and PLACE as far as the grasp goes."""
    world = observer.world
    box = world.config
    phi = float(rng.uniform(-math.pi, math.pi))
    rho = rng.uniform(box.grasp_low, box.grasp_high)
    psi = float(rng.uniform(-math.pi, math.pi))
    observer.execute("ORBIT", (wrap_scalar(phi - observer.phi()),))
    observer.start()
    at, s = observer.phi(), observer.aspect
    s2 = observer.act("GRASP", rho).aspect
    tally.add((s, "GRASP", s2), rule.predict(s, at, rho), truth)
    if not world.grasping:
        return
    held_row = nearest(rows, lambda r: r["aspect_to"] == s2 and bool(r["aspect_released"]), at, rho)
    held = observer.snapshot()
    released = observer.act("RELEASE", ()).aspect
    tally.add((s2, "RELEASE", released), held_row.get("aspect_released"), truth)
    observer.resume(held)
    lifted = observer.act("LIFT", ()).aspect
    tally.add((s2, "LIFT", lifted), held_row.get("aspect_lifted"), truth)
    if not world.lifted:
        return
    up_row = nearest(rows, lambda r: r["aspect_lifted"] == lifted and r["lifted"], at, rho)
    placed = observer.act("PLACE", (psi,)).aspect
    tally.add((lifted, "PLACE", placed), place_prediction(up_row, psi, box.lift), truth)
