"""`python -m use plan`: reach a goal aspect with the learned ATG (docs/planning.md).

Each episode places the object at a seeded pose (the same poses for every planner under one
--seed), perceives its aspect and acts through the world driver with online perception, choosing
each action by finite-horizon value iteration over the learned model (use.planner) from the aspect
it perceives now, until it perceives the goal or the budget runs out; --planner random acts at
random instead, on the same episodes.

Outputs under --out: episodes/ and plan_trace/ (Parquet parts), summary.json (success rate and
mean actions with 95 % intervals), recordings/episode-NNNNN.rrd (Rerun: the camera, the actions
and the plan on the learned ATG per step; use.plan_recording), and DuckDB views `plan_episodes`
and `plan_trace` over every planning folder next to it.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pyarrow as pa
from tqdm import tqdm

from atglab.cli import add_options, from_args
from atglab.errors import AtgError
from atglab.objects import DEFAULT_OBJECT, get_object
from atglab.parts import file_metadata, write_bytes_atomic, write_part
from atglab.version import code_version
from atglab.views import DEFAULT_DB, add_folder_views
from collect.config import WorldConfig
from learn.library import DEFAULT_LIBRARY, load_library
from learn.ring import Ring
from use.bearing_plan import BearingPlanner, view_reachable
from use.belief import Library
from use.episode import IdentifyConfig, candidates
from use.goals import GOAL_HELP, GoalError, parse_goal
from use.grasp_bearing import BearingGrasp, BearingRings
from use.plan_episode import PlanConfig, PlanResult, episode_seeds, run_episode
from use.plan_recording import write_plan_recording
from use.planner import Planner, edge_means, with_release
from use.ring_belief import RingLibrary
from use.surprise import Model, parse_disturbance

DEFAULT_ROOT = Path("data/plan")

EPISODES = pa.schema(
    [
        ("episode", pa.int64()),
        ("planner", pa.string()),
        ("seed", pa.int64()),  # the world's: the object's pose
        ("object", pa.string()),
        ("goal", pa.string()),
        ("start_aspect", pa.string()),
        ("final_aspect", pa.string()),
        ("success", pa.bool_()),  # the goal perceived within the budget
        ("actions", pa.int64()),
        ("planned_success", pa.float64()),  # the model's P_budget from the first view
        ("budget", pa.int64()),
        ("wall_s_per_action", pa.float64()),  # incl. choosing
        # Surprise (use.surprise): the disturbance, the action after which it happened (null:
        # none did), the triggers that re-localised, the object whose model planned last.
        ("disturb", pa.string()),
        ("disturbed_at", pa.int64()),
        ("surprises", pa.int64()),
        ("final_model", pa.string()),
    ]
)
TRACE = pa.schema(
    [
        ("episode", pa.int64()),
        ("t", pa.int64()),  # the t-th action
        ("action", pa.string()),
        ("rho", pa.list_(pa.float64())),
        ("aspect_before", pa.string()),
        ("aspect_after", pa.string()),
        ("success_p", pa.float64()),  # the plan's success probability when chosen (null: random)
        ("surprise", pa.float64()),  # -log p(aspect_after) under the model
        ("goal", pa.bool_()),
        ("model", pa.string()),  # the object whose model chose the action (use.surprise)
        ("belief_surprise", pa.float64()),  # -log p(aspect_after | history) under its filter
        ("surprised", pa.bool_()),  # the outcome triggered the re-localisation
    ]
)


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a proportion k / n."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def mean_interval(values: list[int], z: float = 1.96) -> list[float] | None:
    """The normal interval of a mean (None below two values)."""
    if len(values) < 2:
        return None
    m, se = float(np.mean(values)), float(np.std(values, ddof=1) / math.sqrt(len(values)))
    return [m - z * se, m + z * se]


def summarise(results: list[PlanResult], cfg: PlanConfig) -> dict:
    rows = [r.episode for r in results]
    n = len(rows)
    wins = [r for r in rows if r["success"]]
    actions = [r["actions"] for r in rows]
    won = [r["actions"] for r in wins]
    return {
        "planner": cfg.planner,
        "episodes": n,
        "successes": len(wins),
        "success_rate": len(wins) / n,
        "success_interval": list(wilson(len(wins), n)),
        # Every episode's actions: a failure counts the budget it spent.
        "mean_actions": float(np.mean(actions)),
        "mean_actions_interval": mean_interval(actions),
        "mean_actions_success": float(np.mean(won)) if won else None,
        "mean_actions_success_interval": mean_interval(won),
        "mean_planned_success": float(np.mean([r["planned_success"] for r in rows])),
        "wall_s_per_action": float(np.median([r["wall_s_per_action"] for r in rows])),
        "budget": cfg.budget,
        "actions": list(cfg.actions),
        "disturb": cfg.disturb,
        "surprise": cfg.surprise,
        "disturbed": sum(r["disturbed_at"] is not None for r in rows),
    }


def write_outputs(out: Path, results: list[PlanResult], summary: dict) -> None:
    meta = file_metadata(code_version(), {"summary": json.dumps(summary, sort_keys=True)})
    episodes = pa.Table.from_pylist([r.episode for r in results], schema=EPISODES)
    trace = pa.Table.from_pylist([row for r in results for row in r.trace], schema=TRACE)
    write_part(out, "episodes", 0, episodes, meta, schema=EPISODES)
    write_part(out, "plan_trace", 0, trace, meta, schema=TRACE)
    write_bytes_atomic(out / "summary.json", (json.dumps(summary, indent=2) + "\n").encode())


def refresh_plan_views(db_path: Path, root: Path) -> None:
    """DuckDB views over every planning folder under `root`."""
    add_folder_views(db_path, root, {"plan_episodes": "episodes", "plan_trace": "plan_trace"})


def build_planner(
    models: Path, obj: str, goal_text: str, cfg: PlanConfig
) -> tuple[Planner, RingLibrary]:
    """The planner for `goal_text` over `obj`'s learned model in the library at `models`, and
    the library with the model's ring (None if it has none) for the bearing filter."""
    model = load_library(models, [obj])[obj]
    goal = parse_goal(goal_text, get_object(obj))
    lib = Library.build({obj: (tuple(a for a, _ in model.aspects), model.edges)})
    box = WorldConfig()
    grid = IdentifyConfig(
        actions=cfg.actions,
        orbit_candidates=cfg.orbit_candidates,
        grasp_grid=cfg.grasp_grid,
        place_candidates=cfg.place_candidates,
    )
    cands = candidates(grid, box.grasp_low, box.grasp_high)
    cands += [c for c in edge_means(model.edges, cfg.actions) if c not in cands]
    # With LIFT and PLACE the filter is over aspects: the ring is the upright cube's only.
    turns = "PLACE" in cfg.actions
    rings = RingLibrary(lib, (None if turns else model.ring,))
    aspects = [a for a, _ in model.aspects]
    planner: Planner
    if not turns and bearing_grasps(model.ring, model.grasps) and not view_reachable(goal, aspects):
        assert model.ring is not None
        grasp = BearingGrasp(lib, model.ring, model.grasps, rings.cells)
        # The filter reads a GRASP's outcome given the bearing too.
        rings = BearingRings(lib, (model.ring,), grasp=grasp)
        planner = BearingPlanner(lib, goal, with_release(cands), cfg.budget, rings, grasp)
    else:
        planner = Planner(lib, goal, with_release(cands), cfg.budget)
    if not planner.reachable:
        raise GoalError(
            f"goal {goal_text!r}: no aspect of {obj}'s learned model satisfies it "
            "(unreachable under the model)"
        )
    return planner, rings


def bearing_grasps(ring: Ring | None, grasps: tuple) -> bool:
    """Whether GRASP goals plan over the bearing: the model has a ring and GRASPs with bearings
    on it (else they plan over aspects)."""
    return ring is not None and bool(grasps)


def other_models(models: Path, obj: str, goal_text: str, cfg: PlanConfig) -> list[Model]:
    """The library's other objects whose model reaches the goal: what a surprise lets the robot
    consider (use.surprise); none when the trigger is off."""
    if cfg.surprise == "off":
        return []
    out = []
    for name in load_library(models):
        try:
            if name != obj:
                out.append(Model(name, *build_planner(models, name, goal_text, cfg)))
        except GoalError:  # a tag it does not carry, or no aspect of its model satisfies it
            continue
    return out


def add_command(subparsers) -> None:
    parser = subparsers.add_parser(
        "plan",
        help="reach a goal aspect with the learned ATG (value iteration, replanning)",
        description=__doc__.split("\n")[0],
    )
    parser.add_argument(
        "--models", type=Path, default=DEFAULT_LIBRARY, help="the library (python -m learn library)"
    )
    parser.add_argument("--object", default=DEFAULT_OBJECT, help="the object in front of the robot")
    parser.add_argument("--goal", required=True, help=f"the goal: {GOAL_HELP}")
    parser.add_argument("--episodes", type=int, default=10, help="episodes")
    parser.add_argument("--seed", type=int, default=0, help="root seed of the episodes' poses")
    add_options(parser, PlanConfig)
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help=f"output folder (default: {DEFAULT_ROOT}/OBJECT-GOAL-PLANNER)",
    )
    parser.add_argument("--db", type=Path, default=DEFAULT_DB, help="DuckDB file for the views")
    parser.add_argument(
        "--no-recording",
        dest="recording",
        action="store_false",
        help="skip the Rerun recordings (one per episode)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    parser.set_defaults(run=_run)


def _run(args) -> int:
    cfg = from_args(PlanConfig, args)
    if args.episodes < 1 or args.seed < 0:
        raise AtgError("--episodes must be >= 1 and --seed >= 0")
    planner, rings = build_planner(args.models, args.object, args.goal, cfg)
    others = other_models(args.models, args.object, args.goal, cfg)
    if parse_disturbance(cfg.disturb).obj == args.object:
        raise AtgError(f"--disturb {cfg.disturb}: the object is {args.object} already")
    slug = re.sub(r"[^A-Za-z0-9]+", "-", args.goal).strip("-")
    out = args.out or DEFAULT_ROOT / f"{args.object}-{slug}-{cfg.planner}"
    results = []
    planners = {args.object: planner, **{m.name: m.planner for m in others}}
    seeds = episode_seeds(args.episodes, args.seed)
    for episode, seed in enumerate(tqdm(seeds, desc="episodes", unit="ep", disable=args.quiet)):
        result = run_episode(
            planner, rings, cfg, episode, seed, args.object, others, keep_frames=args.recording
        )
        if args.recording:
            write_plan_recording(out, result, planners)
            result.frames.clear()  # written: the images need not wait for the summary
        results.append(result)
    summary = summarise(results, cfg)
    summary.update(object=args.object, goal=args.goal, seed=args.seed, models=str(args.models))
    write_outputs(out, results, summary)
    refresh_plan_views(args.db, out.parent)
    if not args.quiet:
        print(json.dumps(summary, indent=2))
    return 0
