"""One planning episode on the simulator: the object at a seeded pose, the robot perceiving its
aspect and acting until it perceives the goal or the budget runs out (use/plan.py runs them).

The planner (use.planner) replans after every action from the perceived aspect, so an outcome the
plan did not expect costs one action, not the plan. A GRASP that left the aspect as it was is not
tried again from the same place (until an ORBIT moves the robot): there its outcome repeats. Nor
is a PLACE turn that set the object down as it was picked up, since the retreat returns the robot
to where the grasp began.
The random baseline draws the action type the hands' state offers, then its parameters uniformly
over the action's box (RELEASE or LIFT while holding, PLACE while lifted), as the random learner
does. A disturbance (use.surprise) happens between
two actions; an outcome the trigger finds surprising re-localises the robot and lets the
library's other objects' models compete for the planning.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from atglab.cli import option
from atglab.seeding import Stream, make_rng
from collect import WorldDriver
from collect.config import LiftConfig, WorldConfig
from collect.settings import action_set, action_set_text
from collect.world import World
from learn import available_actions
from use import ring_belief
from use.bearing_plan import BearingPlanner
from use.belief import observed, outcomes
from use.planner import Candidate, Planner, PlanStep
from use.ring_belief import RingLibrary
from use.surprise import DISTURB_HELP, TRIGGERS, Model, Tracker, disturb, parse_disturbance

PLANNERS = ("value", "random")  # random: the baseline
SAME_TURN = math.radians(2.0)  # two PLACE turns closer than this repeat each other


@dataclass(frozen=True)
class PlanConfig:
    """A planning run: the `option` fields are flags of `python -m use plan`."""

    planner: str = option(
        "value", "value iteration over the learned ATG, or random actions", choices=PLANNERS
    )
    budget: int = option(10, "actions at most per episode")
    actions: tuple[str, ...] = option(
        ("ORBIT", "GRASP"),
        "action set: ORBIT only, ORBIT and GRASP, or with LIFT and PLACE (planned over aspects: "
        "the bearing filter has no state for a lifted or turned object)",
        type=action_set,
        text=action_set_text,
        metavar="{orbit|orbit,grasp|orbit,grasp,lift,place}",
    )
    disturb: str = option(
        "none", f"disturb the world mid-episode: {DISTURB_HELP}", metavar="none|nudge|swap:OBJECT"
    )
    surprise: str = option(
        "cusum",
        "the trigger that re-localises on a surprising outcome (use.surprise), or off",
        choices=TRIGGERS,
        metavar="{" + "|".join(TRIGGERS) + "}",
    )
    # ORBIT thetas evenly over the turn and the GRASP grid over the box (use.episode.candidates),
    # besides every learned edge's mean.
    orbit_candidates: int = 72
    grasp_grid: tuple[int, int, int] = (3, 1, 3)
    # With PLACE, psi at as many points evenly over [-pi, pi), the learner's domain for it.
    place_candidates: int = 24

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise ValueError(f"planner must be one of {', '.join(PLANNERS)}, got {self.planner!r}")
        if self.budget < 1:
            raise ValueError(f"budget must be >= 1, got {self.budget!r}")
        if self.surprise not in TRIGGERS:
            raise ValueError(
                f"surprise must be one of {', '.join(TRIGGERS)}, got {self.surprise!r}"
            )
        parse_disturbance(self.disturb)


@dataclass(frozen=True)
class Frame:
    """What the recording shows after `t` actions (use.plan_recording): the camera image, the
    aspect the next action starts from, the plan for it, and whose model made the plan."""

    t: int
    rgb: np.ndarray | None
    aspect: str
    plan: list[PlanStep]  # empty: no plan (the goal, the budget spent, or the random baseline)
    model: str


@dataclass
class PlanResult:
    episode: dict
    trace: list[dict]
    frames: list[Frame] = field(default_factory=list)  # with keep_frames only


class _Run:
    """One episode's robot, its choices and its trace rows."""

    def __init__(
        self, models: list[Model], cfg: PlanConfig, obj: str, seed: int, keep_frames: bool
    ) -> None:
        self.cfg, self.seed, self.keep_frames = cfg, seed, keep_frames
        self.robot = WorldDriver(World(WorldConfig(object=obj), seed=seed))
        self.robot.look()
        self.bcfg = models[0].planner.cfg.belief
        # The bearing filters (or, without a ring, the aspect filters) of use.ring_belief of the
        # object the robot was told of and, after a surprise, of the library's other objects.
        self.tracker = Tracker(models, self.robot.aspect, self.bcfg, cfg.surprise)
        self.disturbance = parse_disturbance(cfg.disturb)
        self.disturbed_at: int | None = None  # the action after which it happened
        self.rng = make_rng(seed, Stream.PLAN, 1)
        self.box = self.robot.world.config
        # Candidates whose outcome repeats from here: GRASPs that left the aspect as it was since
        # the last ORBIT, and PLACE turns that set the object down as it was picked up.
        self.tried: set[int] = set()
        self.held_from: str | None = None  # the resting aspect the latest hold was taken from
        # Where GRASPs failed (the bearing filter after each, summed; use.bearing_plan).
        self.failed: np.ndarray | None = None
        self.trace: list[dict] = []
        self.frames: list[Frame] = []
        self.plan: list[PlanStep] = []  # the latest decision's plan, kept for the frames

    @property
    def planner(self) -> Planner:
        return self.tracker.model.planner

    def pick(self, remaining: int) -> tuple[str, tuple[float, ...], int | None, float | None]:
        """(action, rho, candidate index, planned success probability)."""
        grasping, lifted = self.robot.world.grasping, self.robot.world.lifted
        if self.cfg.planner == "random":
            kinds = available_actions(self.cfg.actions, grasping, lifted)
            if (grasping or lifted) and len(kinds) == 1:  # RELEASE or PLACE alone: no draw
                kind = kinds[0]
            else:
                kind = kinds[int(self.rng.integers(len(kinds)))]
            if kind in ("ORBIT", "PLACE"):
                return kind, (float(self.rng.uniform(-math.pi, math.pi)),), None, None
            if kind == "GRASP":
                rho = self.rng.uniform(self.box.grasp_low, self.box.grasp_high)
                return "GRASP", tuple(float(v) for v in rho), None, None
            return kind, (), None, None
        f, rings = self.tracker.belief.filters[0], self.tracker.model.rings
        if isinstance(self.planner, BearingPlanner) and not grasping and f.size == rings.cells:
            d = self.planner.decide_bearing(f, remaining, self.tried, self.failed)
            return d.action, d.rho, d.index, d.success
        # The first step's outcome odds from the bearing filter, the rest over aspects.
        nxt = np.stack(
            [ring_belief.predict(rings, f, 0, a, r, self.bcfg)[1] for a, r in self.planner.cands]
        )
        d = self.planner.decide_from(nxt, remaining, grasping, self.tried, lifted)
        if self.keep_frames:  # read-only: the plan the decision starts
            self.plan = self.planner.path(self.robot.aspect, remaining, d, nxt[d.index])
        return d.action, d.rho, d.index, d.success

    def keep_frame(self, t: int, plan: list[PlanStep]) -> None:
        if self.keep_frames:
            rgb = None if self.robot.observation is None else self.robot.observation.rgb
            name = _name(self, self.planner)
            self.frames.append(Frame(t, rgb, self.robot.aspect, plan, name))

    def maybe_disturb(self, done: int) -> None:
        """The disturbance, once, before the next action: after action K (`done` actions so
        far), or after the first one from K on that left the hands empty."""
        d = self.disturbance
        if d.kind != "none" and self.disturbed_at is None and done >= d.after:
            if not self.robot.world.grasping:
                disturb(self.robot, d, self.seed)
                self.disturbed_at = done

    def step(self, t: int, remaining: int) -> None:
        self.maybe_disturb(t - 1)
        before, planner = self.robot.aspect, self.planner
        action, rho, index, success = self.pick(remaining)
        self.keep_frame(t - 1, self.plan)
        self.robot.act(action, rho)
        after = self.robot.aspect
        belief_surprise, surprised = self.tracker.step(action, rho, after)
        if surprised or action == "PLACE" or self.planner is not planner:
            # Re-localised, another object's model, or the object lies otherwise: afresh.
            self.failed = None
        elif action == "GRASP" and after == before and isinstance(planner, BearingPlanner):
            here = planner.failed_place(self.tracker.belief.filters[0])
            self.failed = here if self.failed is None else self.failed + here
        if action == "GRASP" and after != before:
            self.held_from = before
        if action == "ORBIT" or self.planner is not planner:  # indices are the planner's
            self.tried.clear()
        elif action == "GRASP" and index is not None and after == before:
            self.tried.add(index)
        elif action == "PLACE":
            # The retreat ends where the grasp began: a turn that left the object as it was
            # repeats from here (the same hold, the same turn), and so does every psi the world
            # clips to the same turn; a turn that changed the aspect starts afresh.
            if after == self.held_from:
                self.tried |= same_turns(self.planner.cands, rho[0], self.box.lift)
            else:
                self.tried.clear()
        lib, b = planner.lib, planner.cfg.belief
        pz = observed(outcomes(lib, 0, lib.vocab[lib.index(before)], action, rho, b), b)
        self.trace.append(
            {
                "t": t,
                "action": action,
                "rho": [float(v) for v in rho],
                "aspect_before": before,
                "aspect_after": after,
                "success_p": success,
                "surprise": -math.log(float(pz[lib.index(after)])),
                "goal": planner.goal.holds(after),
                "model": _name(self, planner),  # whose model chose the action
                "belief_surprise": belief_surprise,
                "surprised": surprised,
            }
        )


def same_turns(cands: Sequence[Candidate], psi: float, lift: LiftConfig) -> set[int]:
    """The indices of the PLACE candidates the world turns as it turns psi: it clips psi to the
    forearms' reach (LiftConfig.turn), so every psi beyond an end is that end."""
    return {
        i
        for i, (a, r) in enumerate(cands)
        if a == "PLACE" and abs(lift.turn(r[0]) - lift.turn(psi)) < SAME_TURN
    }


def _name(run: _Run, planner: Planner) -> str:
    return next(m.name for m in run.tracker.models if m.planner is planner)


def run_episode(
    planner: Planner,
    rings: RingLibrary,
    cfg: PlanConfig,
    episode: int,
    seed: int,
    obj: str,
    others: Sequence[Model] = (),
    keep_frames: bool = False,
) -> PlanResult:
    """Act from the seeded start until the goal is perceived or `cfg.budget` actions are spent
    (`rings`: the planner's library with the object's ring, for the bearing filter; `others`:
    the library's other objects a surprise lets the robot consider, use.surprise; `keep_frames`:
    keep what the recording shows, which changes no decision)."""
    run = _Run([Model(obj, planner, rings), *others], cfg, obj, seed, keep_frames)
    goal = planner.goal
    start = run.robot.aspect
    started = time.perf_counter()
    t = 0
    while not goal.holds(run.robot.aspect) and t < cfg.budget:
        t += 1
        run.step(t, cfg.budget - t + 1)
    wall = (time.perf_counter() - started) / max(t, 1)
    run.keep_frame(t, [])
    final = run.robot.aspect
    run.robot.close()
    for row in run.trace:
        row["episode"] = episode
    row = {
        "episode": episode,
        "planner": cfg.planner,
        "seed": seed,
        "object": obj,
        "goal": goal.text,
        "start_aspect": start,
        "final_aspect": final,
        "success": goal.holds(final),
        "actions": t,
        "planned_success": planner.success(start, cfg.budget),
        "budget": cfg.budget,
        "wall_s_per_action": wall,
        "disturb": cfg.disturb,
        "disturbed_at": run.disturbed_at,
        "surprises": sum(r["surprised"] for r in run.trace),
        "final_model": run.tracker.model.name,
    }
    return PlanResult(row, run.trace, run.frames)


def episode_seeds(episodes: int, seed: int) -> list[int]:
    """The world seed of each episode, from the root seed: the same for every planner."""
    rng = make_rng(seed, Stream.PLAN, 0)
    return [int(rng.integers(0, 2**31)) for _ in range(episodes)]
