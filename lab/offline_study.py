"""Selection rules on the offline world: the fast research loop (docs/learner.md).

    python -m lab offline [--seeds 100] [--truth data/ground_truth] [--out FILE.md]

Every variant (a learner config and reward) runs on the same seeds of the offline world
(analyze.offline_world), ORBIT only with a budget of 1000 actions or until Algorithm 1 stops, and
ORBIT+GRASP for 400 actions. Scored against the ground truth: model error at 100/300/500 actions
(a stopped run keeps its final model), the first action count at which the mean error reaches
random's mean error at 500, the seeds with every ORBIT edge by 300, the seeds stopped by
Algorithm 1 within 1000 and their model error at the stop, and with GRASP the seeds with every
ground-truth transition by 400. Designs are chosen here; claims come from the simulator.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from analyze.ground_truth import DEFAULT_DIR, read_truth
from analyze.model_error import model_error
from analyze.offline_world import OfflineWorld, load
from atglab.errors import AtgError
from lab.variants import OFFLINE_VARIANTS, pick
from learn import Learner

VARIANTS = pick(OFFLINE_VARIANTS)  # the first is the baseline the others are compared with
CHECKPOINTS = (100, 300, 500)
STOP_BUDGET = 1000
GRASP_BUDGET = 400


@dataclasses.dataclass(frozen=True)
class Outcome:
    curve: np.ndarray  # model error after each action 1..500 (carried forward after a stop)
    complete_at: int | None  # actions until every true ORBIT edge was learned
    stop: int | None  # Algorithm 1's stop within STOP_BUDGET
    stop_error: float


def run_orbit(data, truth, config, reward, seed) -> Outcome:
    env = OfflineWorld(data, seed)
    aspect = env.reset()
    learner = Learner(config, reward=reward, actions=("ORBIT",), seed=seed)
    curve = np.full(CHECKPOINTS[-1], np.nan)
    complete = stop = None
    for step in range(STOP_BUDGET):
        sel = learner.select(aspect)
        after = env(aspect, sel.action, sel.rho)
        learner.update(aspect, sel.action, sel.rho, after, step)
        aspect = after
        means = learner.model.atg.orbit_means()
        if step < len(curve):
            curve[step] = model_error(means, truth.orbit)
        if complete is None and all(k in means for k in truth.orbit):
            complete = step + 1
        if learner.converged():
            stop = step + 1
            break
    error = model_error(learner.model.atg.orbit_means(), truth.orbit)
    if stop is not None and stop < len(curve):
        curve[stop:] = error
    return Outcome(curve, complete, stop, error)


def run_grasp(data, truth_edges, config, reward, seed) -> bool:
    env = OfflineWorld(data, seed)
    aspect = env.reset()
    learner = Learner(config, reward=reward, actions=("ORBIT", "GRASP"), seed=seed)
    for step in range(GRASP_BUDGET):
        sel = learner.select(aspect)
        after = env(aspect, sel.action, sel.rho)
        learner.update(aspect, sel.action, sel.rho, after, step)
        aspect = after
    return all(k in learner.model.atg.edges for k in truth_edges)


def study(truth_dir: Path, seeds: int, variants=VARIANTS, grasp: bool = True) -> str:
    data, truth = load(truth_dir), read_truth(truth_dir)
    truth_edges = [(r["aspect_from"], r["action"], r["aspect_to"]) for r in truth.edges.to_pylist()]
    grasp = grasp and "GRASP" in truth.actions and bool(data.grasps)
    results = {
        name: [run_orbit(data, truth, cfg, reward, s) for s in range(seeds)]
        for name, (cfg, reward) in ((n, (v.config, v.reward)) for n, v in variants.items())
    }
    base = next(iter(results))
    target = float(np.mean([o.curve[-1] for o in results[base]]))
    head = [f"error @{k}" for k in CHECKPOINTS]
    head += [f"reaches {base}'s @500 ({target:.3f}) at", "all 64 by 300", "stops by 1000"]
    head += ["median stop", "error at stop"]
    if grasp:
        head.append(f"all {len(truth_edges)} by {GRASP_BUDGET} (GRASP)")
    lines = ["| variant | " + " | ".join(head) + " |", "|---" * (len(head) + 1) + "|"]
    for name, outs in results.items():
        curves = np.array([o.curve for o in outs])
        mean = curves.mean(axis=0)
        hits = np.flatnonzero(mean <= target)
        stops = [o.stop for o in outs if o.stop is not None]
        cells = [f"{mean[k - 1]:.3f} +/- {curves[:, k - 1].std(ddof=1):.3f}" for k in CHECKPOINTS]
        cells.append(f"{hits[0] + 1}" if hits.size else "never")
        cells.append(f"{sum(o.complete_at is not None and o.complete_at <= 300 for o in outs)}")
        cells.append(f"{len(stops)}")
        cells.append(f"{int(np.median(stops))}" if stops else "-")
        cells.append(
            f"{np.mean([o.stop_error for o in outs if o.stop is not None]):.3f}" if stops else "-"
        )
        if grasp:
            cfg, reward = variants[name].config, variants[name].reward
            got = sum(run_grasp(data, truth_edges, cfg, reward, s) for s in range(seeds))
            cells.append(f"{got}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return (
        f"Offline world, {seeds} seeds (0..{seeds - 1}), counts are seeds of {seeds}.\n\n"
        + "\n".join(lines)
        + "\n"
    )


def add_command(subparsers) -> None:
    parser = subparsers.add_parser(
        "offline", help="selection rules on the offline world", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--truth", type=Path, default=DEFAULT_DIR)
    parser.add_argument("--out", type=Path, default=Path("data/results/offline_rules.md"))
    parser.add_argument("--no-grasp", action="store_true")
    parser.set_defaults(run=_main)


def _main(args) -> int:
    if args.seeds < 2:
        raise AtgError(f"--seeds must be >= 2, got {args.seeds}")
    text = study(args.truth, args.seeds, grasp=not args.no_grasp)  # TruthError: one line, exit 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)
    return 0
