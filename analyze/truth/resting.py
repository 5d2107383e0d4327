"""The orientations the lift ground truth covers: the object resting on each face, and the psi
grid PLACE is measured on, with the probability mass of each point (analyze.truth.lift_truth).

A resting face is named by the face that is on top (atglab.objects.FACES: "+z" is the object
upright, as a trial starts; "+x" has the +x face up). The object keeps the seeded world's position
and yaw, turned about a horizontal axis so that face points up, and settles before anything looks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from atglab.objects import FACES
from collect.config import LiftConfig
from collect.world import World

UPRIGHT = "+z"
# The upright face first (the start of every trial), then the sides, then the bottom up.
RESTING_FACES = ("+z", "+x", "+y", "-x", "-y", "-z")
SETTLE_S = 0.5  # s the turned object settles for before the first look


def face_up_quat(face: str, yaw: float) -> np.ndarray:
    """The object's quaternion (w, x, y, z) with `face` on top, then turned by `yaw` about z."""
    normal = np.array(FACES[face], float)
    up = np.array([0.0, 0.0, 1.0])
    axis = np.cross(normal, up)
    sine, cosine = float(np.linalg.norm(axis)), float(normal @ up)
    if sine < 1e-9:  # on top already, or upside down: half a turn about x
        tilt = np.array([1.0, 0.0, 0.0, 0.0]) if cosine > 0 else np.array([0.0, 1.0, 0.0, 0.0])
    else:
        half = math.atan2(sine, cosine) / 2
        tilt = np.concatenate([[math.cos(half)], math.sin(half) * axis / sine])
    turn = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    out = np.empty(4)
    mujoco.mju_mulQuat(out, turn, tilt)
    return out


def rest_on(world: World, face: str) -> None:
    """Turn the seeded world's object so `face` is on top (its yaw kept) and let it settle; the
    upright face leaves the world untouched, so upright builds match the upright truth's."""
    if face == UPRIGHT:
        return
    sim = world.sim
    adr = sim.ix.cube_qpos
    w, _, _, z = sim.data.qpos[adr + 3 : adr + 7]
    yaw = 2.0 * math.atan2(z, w)
    half = sim.object.half
    sim.data.qpos[adr + 2] = abs(float(np.array(FACES[face]) @ np.array(half)))
    sim.data.qpos[adr + 3 : adr + 7] = face_up_quat(face, yaw)
    sim.data.qvel[:] = 0.0
    mujoco.mj_forward(sim.model, sim.data)
    sim.settle(SETTLE_S)
    sim.tare()


def face_on_top(world: World) -> str:
    """The face whose outward normal points most nearly up now (simulator truth)."""
    adr = world.sim.ix.cube_qpos
    matrix = np.empty(9)
    mujoco.mju_quat2Mat(matrix, world.sim.data.qpos[adr + 3 : adr + 7])
    up = matrix.reshape(3, 3)[2]  # the world's z in the object frame
    return max(FACES, key=lambda f: float(np.array(FACES[f]) @ up))


@dataclass(frozen=True)
class PsiPoint:
    """A PLACE psi the truth executes, and the share of psi ~ U[-pi, pi] it stands for."""

    psi: float
    mass: float


def psi_grid(points: int, lift: LiftConfig | None = None) -> list[PsiPoint]:
    """`points` turns evenly over the arms' reach [turn_min, turn_max]: each stands for the psi
    nearer to it than to its neighbours, the two ends also for every psi the world clips to them
    (PLACE turns by psi clipped to the reach, so those psi are one placement)."""
    lift = lift or LiftConfig()
    low, high = lift.turn_min, lift.turn_max
    turns = [low + (high - low) * k / (points - 1) for k in range(points)] if points > 1 else [0.0]
    edges = [-math.pi] + [(a + b) / 2 for a, b in zip(turns, turns[1:], strict=False)] + [math.pi]
    return [
        PsiPoint(round(t, 6), (edges[k + 1] - edges[k]) / (2 * math.pi))
        for k, t in enumerate(turns)
    ]
