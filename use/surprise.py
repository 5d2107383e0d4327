"""Surprise and correction while planning (docs/planning.md, *Surprise*).

Disturbances of the simulated world mid-episode (`--disturb`):

- `nudge`: the object is pushed NUDGE_OFFSET (5 cm) along the floor in a seeded direction and
  turned NUDGE_TURN (30 deg) about its vertical axis in a seeded sense (stream DISTURB of the
  episode's world seed), as a passer-by's knock would: a turn of most of an aspect's arc
  (38-54 deg on the ARcube's ring), so the robot's bearing belief is stale;
- `swap:OBJECT`: the object is replaced by catalogue object OBJECT in the same state (use.episode
  swap_object), the robot and all.

Either happens after action K (`@K`, default DISTURB_AFTER), or after the first action from K
on that leaves the hands empty (nobody knocks a held object), and the robot does not see it
until its next action's outcome.

The correction (`--surprise`): each outcome's surprise s = -log p(z | history, a, rho) under the
bearing filter of the model that chose the action. When the trigger fires (`cusum`: Page's CUSUM
S = max(0, S + s - CUSUM_DRIFT) above CUSUM_H, or one GRASP outcome above GRASP_H under a filter
that reads GRASPs by the bearing; `threshold`: one s above THRESHOLD_H), the robot
re-localises: every candidate object's bearing filter restarts from the perceived aspect alone
(uniform over that aspect's arc, use.ring_belief.initial), and the library's other objects whose
model can reach the goal join the belief with the evidence of the current model. From then on
each candidate's filter and log-evidence follow every outcome, and the object with the most
evidence plans (ties: the one planning now).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import mujoco
import numpy as np

from atglab.objects import get_object
from atglab.seeding import Stream, make_rng
from collect import WorldDriver
from use import ring_belief
from use.belief import BeliefConfig
from use.episode import swap_object
from use.grasp_bearing import BearingRings
from use.planner import Planner
from use.ring_belief import RingBelief, RingLibrary

NUDGE_OFFSET = 0.05  # m along the floor
NUDGE_TURN = math.radians(30.0)  # about the object's vertical axis
NUDGE_SETTLE = 0.3  # s of physics after the push, so the object rests on the floor again
DISTURB_AFTER = 1  # the action after which a disturbance happens, unless `@K` says otherwise
DISTURB_HELP = (
    "none, nudge (5 cm and 30 deg about z) or swap:OBJECT (a catalogue object), after action K "
    f"given as @K ({DISTURB_AFTER} without)"
)

TRIGGERS = ("cusum", "threshold", "off")
# Chosen on root seed 0 (docs/planning.md): undisturbed, an ORBIT outcome costs at most 4.8 nats
# (an overshoot past a narrow region) and a failed GRASP at most 1.6; a view the model has never
# seen (its floor) about 6.6.
CUSUM_DRIFT = 1.5  # nats subtracted per outcome: failed GRASPs (0.7-1.6 nats) do not add up
CUSUM_H = 4.0  # nats: one outcome above 5.5, or two above 3.5 in a row
THRESHOLD_H = 5.0  # nats: one outcome the filter gave less than 0.7 %
# Where the filter reads GRASPs by the bearing (use.grasp_bearing) an undisturbed GRASP outcome
# costs at most 0.96 nats, the first after a nudge up to 4.83 (docs/results/plan_surprise_nats.md):
# the failed grasp ends in the neighbouring view. Chosen on episode seeds 2 and 3 (docs/studies.md).
GRASP_H = 3.5  # nats: one such GRASP outcome fires the CUSUM trigger at once

_SPEC = re.compile(r"^(none|nudge|swap:(?P<obj>[^@\s]+))(@(?P<k>\d+))?$")


@dataclass(frozen=True)
class Disturbance:
    kind: str  # none, nudge or swap
    obj: str | None = None  # swap's object
    after: int = DISTURB_AFTER


def parse_disturbance(text: str) -> Disturbance:
    """`none`, `nudge`, `swap:OBJECT`, each with an optional `@K`; ValueError if not."""
    m = _SPEC.match(text.strip())
    if m is None:
        raise ValueError(f"disturb must be none, nudge or swap:OBJECT (then @K), got {text!r}")
    kind = m.group(1).split(":")[0]
    if kind == "none" and m.group("k") is not None:
        raise ValueError("disturb none takes no @K")
    obj = m.group("obj")
    if obj is not None:
        get_object(obj)  # an unknown object lists the catalogue (a ValueError)
    after = int(m.group("k")) if m.group("k") is not None else DISTURB_AFTER
    return Disturbance(kind, obj, after)


def nudge(robot: WorldDriver, seed: int) -> tuple[np.ndarray, float]:
    """Push and turn the object (module docstring) and let it settle; (offset xy, turn)."""
    rng = make_rng(seed, Stream.DISTURB)
    direction = float(rng.uniform(-math.pi, math.pi))
    turn = NUDGE_TURN * (1.0 if rng.random() < 0.5 else -1.0)
    offset = NUDGE_OFFSET * np.array([math.cos(direction), math.sin(direction)])
    sim = robot.world.sim
    adr = sim.ix.cube_qpos
    dof = sim.model.jnt_dofadr[sim.model.joint("cube").id]
    sim.data.qpos[adr : adr + 2] += offset
    spin = np.array([math.cos(turn / 2), 0.0, 0.0, math.sin(turn / 2)])
    quat = np.empty(4)
    mujoco.mju_mulQuat(quat, spin, sim.data.qpos[adr + 3 : adr + 7].copy())
    sim.data.qpos[adr + 3 : adr + 7] = quat
    sim.data.qvel[dof : dof + 6] = 0.0
    mujoco.mj_forward(sim.model, sim.data)
    sim.settle(NUDGE_SETTLE)
    return offset, turn


def disturb(robot: WorldDriver, d: Disturbance, seed: int) -> None:
    """Apply disturbance `d` to the robot's world (nothing for `none`)."""
    if d.kind == "nudge":
        nudge(robot, seed)
    elif d.kind == "swap":
        assert d.obj is not None
        swap_object(robot, d.obj)


@dataclass(frozen=True)
class Model:
    """One candidate object's planner and its library with the ring, for its bearing filter."""

    name: str
    planner: Planner
    rings: RingLibrary


class Tracker:
    """The candidate objects' bearing filters and log-evidence, the surprise trigger and which
    object's model plans (module docstring). models[0] is the object the robot was told of; it
    alone is tracked until the first trigger."""

    def __init__(self, models: list[Model], z: str, cfg: BeliefConfig, trigger: str) -> None:
        if trigger not in TRIGGERS:
            raise ValueError(f"trigger must be one of {', '.join(TRIGGERS)}, got {trigger!r}")
        self.models, self.cfg, self.trigger = models, cfg, trigger
        self.filters: dict[int, RingBelief] = {0: ring_belief.initial(models[0].rings, z, cfg)[0]}
        self.log_evidence: dict[int, float] = {0: 0.0}
        self.current = 0
        self.stat = 0.0  # the CUSUM

    @property
    def model(self) -> Model:
        return self.models[self.current]

    @property
    def belief(self) -> RingBelief:
        return self.filters[self.current]

    def step(self, action: str, rho: tuple[float, ...], z: str) -> tuple[float, bool]:
        """Every tracked filter after (action, rho) and the perceived aspect z; the surprise of z
        under the model that chose the action, and whether it triggered the reset."""
        surprise = 0.0
        for o, b in self.filters.items():
            self.filters[o], lev = ring_belief.step(
                self.models[o].rings, b, action, rho, z, self.cfg
            )
            self.log_evidence[o] += float(lev[0])
            if o == self.current:
                surprise = -float(lev[0])
        fired = self.fires(surprise, action)
        if fired:
            self.reset(z)
        best = max(self.log_evidence.values())
        if self.log_evidence[self.current] < best:
            self.current = min(o for o, v in self.log_evidence.items() if v == best)
        return surprise, fired

    def fires(self, surprise: float, action: str) -> bool:
        """Whether the trigger fires on an outcome of `surprise` nats after `action`."""
        if self.trigger == "threshold":
            return surprise > THRESHOLD_H
        if self.trigger == "cusum":
            self.stat = max(0.0, self.stat + surprise - CUSUM_DRIFT)
            rings = self.model.rings
            by_bearing = isinstance(rings, BearingRings) and rings.grasp is not None
            if self.stat > CUSUM_H or (action == "GRASP" and by_bearing and surprise > GRASP_H):
                self.stat = 0.0
                return True
        return False

    def reset(self, z: str) -> None:
        """Re-localise every candidate from the perceived aspect alone; the objects not yet
        tracked start with the current model's evidence."""
        lead = self.log_evidence[self.current]
        for o, m in enumerate(self.models):
            self.filters[o] = ring_belief.initial(m.rings, z, self.cfg)[0]
            self.log_evidence.setdefault(o, lead)
