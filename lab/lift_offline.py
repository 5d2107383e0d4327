"""imsl against random with LIFT and PLACE on the offline lift world (the fast research loop).

    python -m lab lift-offline [--truth DIR] [--seeds N] [--budget B] [--workers W] [--out FILE]

Each seed runs the default imsl learner for up to B actions (Algorithm 1's stop ends it early, as
in a trial) and random for up to 3 B, on analyze.truth.lift_world, and counts the lift truth's
transitions of mass >= 1 % each has made. The table gives them at four checkpoints, how many
seeds made them all and when, the stops, and the ratio of actions to complete, random over imsl
(random censored at 3 B, imsl at B), with its paired bootstrap 95 % interval over the seeds.
Designs are chosen here; claims come from the simulator (docs/learner.md).
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from analyze.truth.lift_truth import read_masses
from analyze.truth.lift_world import LiftWorld, load_lift
from atglab.errors import AtgError
from atglab.parts import write_bytes_atomic
from learn import Learner, LearnerConfig, closed_loop

LIFT_TRUTH = Path("data/ground_truth/ARcube-orbit-grasp-lift-place")
ACTIONS = ("ORBIT", "GRASP", "LIFT", "PLACE")
POLICIES = ("imsl", "random")
RANDOM_FACTOR = 3  # random's budget, and its censoring, in multiples of imsl's
BOOTSTRAP = 10_000


@dataclass(frozen=True)
class Trial:
    found: tuple[int, ...]  # transitions of mass >= 1 % made by each checkpoint
    complete_at: int | None  # actions until every one of them was made
    stop: int | None  # Algorithm 1's stop (imsl), None if it ran its budget
    complete_at_stop: bool
    final: int  # made by the end of the run (its budget or its stop)


def run_trial(truth_dir: Path, policy: str, seed: int, budget: int, points: tuple[int, ...]):
    """One seed of one policy on the offline lift world."""
    data, heavy = _load(truth_dir)
    env = LiftWorld(data, seed)
    aspect = env.reset()
    learner = Learner(LearnerConfig(policy=policy), "meanvar", ACTIONS, seed)
    made: set = set()
    found, complete, stop = [], None, None
    for turn in closed_loop(learner, env, aspect, budget):
        key = (turn.before, turn.selection.action, turn.after)
        if key in heavy:
            made.add(key)
        if complete is None and len(made) == len(heavy):
            complete = turn.step + 1
        if turn.step + 1 in points:
            found.append(len(made))
        if policy == "imsl" and learner.converged():
            stop = turn.step + 1
            break
    found += [len(made)] * (len(points) - len(found))  # a stopped run keeps its model
    complete_at_stop = stop is not None and len(made) == len(heavy)
    return Trial(tuple(found), complete, stop, complete_at_stop, len(made))


_CACHE: dict[Path, tuple] = {}


def _load(truth_dir: Path):
    if truth_dir not in _CACHE:
        _CACHE[truth_dir] = (load_lift(truth_dir), read_masses(truth_dir).heavy())
    return _CACHE[truth_dir]


def _job(job) -> Trial:
    return run_trial(*job)


def study(
    truth_dir: Path, seeds: int, budget: int, first_seed: int = 0, workers: int = 1, progress=True
) -> str:
    heavy = len(_load(truth_dir)[1])
    points = tuple(budget * k // 4 for k in (1, 2, 3, 4))
    long = budget * RANDOM_FACTOR
    jobs = [
        (truth_dir, p, s, budget if p == "imsl" else long, points)
        for s in range(first_seed, first_seed + seeds)
        for p in POLICIES
    ]
    pool = ProcessPoolExecutor(workers) if workers > 1 else None
    try:
        run = pool.map if pool is not None else map
        bar = tqdm(run(_job, jobs), total=len(jobs), desc="lift offline", disable=not progress)
        trials = list(bar)
    finally:
        if pool is not None:
            pool.shutdown()
    by = {p: trials[i :: len(POLICIES)] for i, p in enumerate(POLICIES)}
    head = [f"found @{k}" for k in points]
    head += ["found at its end", f"all {heavy} within {budget}", "median actions to all"]
    head += ["stops", "complete at stop"]
    lines = ["| policy | " + " | ".join(head) + " |", "|---" * (len(head) + 1) + "|"]
    for policy, outs in by.items():
        found = np.array([o.found for o in outs])
        done = [o.complete_at for o in outs if o.complete_at is not None]
        cells = [
            f"{found[:, j].mean():.1f} ({found[:, j].min()}-{found[:, j].max()})"
            for j in range(len(points))
        ]
        final = np.array([o.final for o in outs])
        cells.append(f"{final.mean():.1f} ({final.min()}-{final.max()})")
        cells.append(str(sum(d <= budget for d in done)))
        cells.append(f"{int(np.median(done))} ({len(done)} of {seeds})" if done else "-")
        cells.append(str(sum(o.stop is not None for o in outs)))
        cells.append(str(sum(o.complete_at_stop for o in outs)))
        lines.append(f"| {policy} | " + " | ".join(cells) + " |")
    imsl = np.array([o.complete_at or budget for o in by["imsl"]], float)
    rand = np.array([o.complete_at or long for o in by["random"]], float)
    rng = np.random.default_rng(0)
    draws = rng.integers(0, seeds, (BOOTSTRAP, seeds))
    ratios = rand[draws].mean(axis=1) / imsl[draws].mean(axis=1)
    low, high = np.percentile(ratios, [2.5, 97.5])
    text = (
        f"Offline lift world ({truth_dir}), {seeds} seeds ({first_seed}..{first_seed + seeds - 1}):"
        f" transitions of mass >= 1 % made, of {heavy}, mean (min-max); imsl runs {budget} actions"
        f" or until Algorithm 1 stops, random {long}.\n\n" + "\n".join(lines) + "\n\n"
        f"Actions to make them all, random (censored at {long}) over imsl (censored at {budget}):"
        f" {rand.mean() / imsl.mean():.2f} (bootstrap 95 % {low:.2f}-{high:.2f}).\n"
    )
    return text


def add_command(subparsers) -> None:
    parser = subparsers.add_parser(
        "lift-offline",
        help="imsl against random with LIFT and PLACE on the offline lift world",
        description=__doc__.split("\n")[0],
    )
    parser.add_argument("--truth", type=Path, default=LIFT_TRUTH, help="lift ground-truth folder")
    parser.add_argument("--seeds", type=int, default=20, help="seeds: FIRST_SEED .. + SEEDS-1")
    parser.add_argument("--first-seed", type=int, default=0, help="first seed")
    parser.add_argument("--budget", type=int, default=1000, help="imsl's actions (random: 3x)")
    parser.add_argument("--workers", type=int, default=1, help="processes")
    parser.add_argument(
        "--out", type=Path, default=Path("data/results/lift_offline.md"), help="the Markdown table"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=_main)


def _main(args) -> int:
    for name in ("seeds", "budget", "workers"):
        if getattr(args, name) < (2 if name == "seeds" else 1):
            raise AtgError(f"--{name} must be >= {2 if name == 'seeds' else 1}")
    if args.first_seed < 0:
        raise AtgError(f"--first-seed must be >= 0, got {args.first_seed}")
    _load(args.truth)  # a missing truth is one line before any work (TruthError)
    text = study(args.truth, args.seeds, args.budget, args.first_seed, args.workers, not args.quiet)
    write_bytes_atomic(args.out, text.encode())
    print(text, end="")
    return 0
