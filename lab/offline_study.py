"""Selection rules on the offline world: the fast research loop (docs/learner.md).

    python -m lab offline [--seeds 100] [--truth data/ground_truth] [--out FILE.md]
                          [--variants NAME ...] [--no-grasp] [--workers 2]
                          [--predictive plugin|student]

Every variant (a learner config and reward) runs on the same seeds of the offline world
(analyze.offline_world), ORBIT only with a budget of 1000 actions or until Algorithm 1 stops, and
ORBIT+GRASP for 400 actions. Scored against the ground truth: model error at 100/300/500 actions
(a stopped run keeps its final model), the first action count at which the mean error reaches
random's mean error at 500, the forward model's held-out ORBIT log-likelihood at 250 and 500
(analyze.forward_model under the `--predictive` edge density, scored every 50 actions) and the
first of those checkpoints at which the mean log-likelihood reaches random's at 500 (issue 10's
target: 250 or earlier), the seeds with every ORBIT edge by 300, the seeds stopped by Algorithm 1
within 1000 and their model error at the stop, and with GRASP the seeds with every ground-truth
transition by 400. Designs are chosen here; claims come from the simulator.
"""

from __future__ import annotations

import dataclasses
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from analyze.forward_model import orbit_queries
from analyze.forward_model import score as forward_score
from analyze.ground_truth import DEFAULT_DIR, read_truth
from analyze.model_error import model_error
from analyze.offline_world import OfflineWorld, load
from atglab.errors import AtgError
from lab.variants import OFFLINE_VARIANTS, pick
from learn import Learner, closed_loop
from learn.forward import PREDICTIVES

VARIANTS = pick(OFFLINE_VARIANTS)  # the first is the baseline the others are compared with
CHECKPOINTS = (100, 300, 500)
STOP_BUDGET = 1000
GRASP_BUDGET = 400
FORWARD_EVERY = 50  # the forward model is scored every 50 actions, as in the error trace
FORWARD_CHECKPOINTS = (250, 500)


@dataclasses.dataclass(frozen=True)
class Outcome:
    curve: np.ndarray  # model error after each action 1..500 (carried forward after a stop)
    complete_at: int | None  # actions until every true ORBIT edge was learned
    stop: int | None  # Algorithm 1's stop within STOP_BUDGET
    stop_error: float
    ll: np.ndarray  # held-out ORBIT log-likelihood after 50, 100, ..., 500 actions


def run_orbit(data, truth, config, reward, seed, queries=None, predictive="plugin") -> Outcome:
    env = OfflineWorld(data, seed)
    aspect = env.reset()
    learner = Learner(config, reward=reward, actions=("ORBIT",), seed=seed)
    curve = np.full(CHECKPOINTS[-1], np.nan)
    ll = np.full(CHECKPOINTS[-1] // FORWARD_EVERY, np.nan)
    complete = stop = None
    for turn in closed_loop(learner, env, aspect, STOP_BUDGET):
        step = turn.step
        means = learner.model.atg.orbit_means()
        if step < len(curve):
            curve[step] = model_error(means, truth.orbit)
        if queries is not None and (step + 1) % FORWARD_EVERY == 0 and step < len(curve):
            got = forward_score(learner.model.atg, queries, predictive=predictive)
            ll[step // FORWARD_EVERY] = got.log_likelihood
        if complete is None and all(k in means for k in truth.orbit):
            complete = step + 1
        if learner.converged():
            stop = step + 1
            break
    error = model_error(learner.model.atg.orbit_means(), truth.orbit)
    if stop is not None and stop < len(curve):
        curve[stop:] = error
        if queries is not None:  # a stopped run keeps its final model
            got = forward_score(learner.model.atg, queries, predictive=predictive)
            ll[stop // FORWARD_EVERY :] = got.log_likelihood
    return Outcome(curve, complete, stop, error, ll)


def run_grasp(data, truth_edges, config, reward, seed) -> bool:
    env = OfflineWorld(data, seed)
    aspect = env.reset()
    learner = Learner(config, reward=reward, actions=("ORBIT", "GRASP"), seed=seed)
    for _ in closed_loop(learner, env, aspect, GRASP_BUDGET):
        pass
    return all(k in learner.model.atg.edges for k in truth_edges)


_WORKER: dict = {}


def _load(truth_dir: Path) -> None:
    """Per process: the offline world's data, the ground truth and the held-out ORBIT queries."""
    data = load(truth_dir)
    _WORKER.update(data=data, truth=read_truth(truth_dir), queries=orbit_queries(data))


def _orbit_job(job) -> Outcome:
    truth_dir, config, reward, seed, predictive = job
    if not _WORKER:
        _load(truth_dir)
    w = _WORKER
    return run_orbit(w["data"], w["truth"], config, reward, seed, w["queries"], predictive)


def _grasp_job(job) -> bool:
    truth_dir, config, reward, seed, truth_edges = job
    if not _WORKER:
        _load(truth_dir)
    return run_grasp(_WORKER["data"], truth_edges, config, reward, seed)


def study(
    truth_dir: Path,
    seeds: int,
    variants=VARIANTS,
    grasp: bool = True,
    workers: int = 1,
    predictive: str = "plugin",
) -> str:
    data, truth = load(truth_dir), read_truth(truth_dir)
    truth_edges = [(r["aspect_from"], r["action"], r["aspect_to"]) for r in truth.edges.to_pylist()]
    grasp = grasp and "GRASP" in truth.actions and bool(data.grasps)
    # Every job is a pure function of its seed and config, so the pool changes nothing but time.
    pool = ProcessPoolExecutor(workers) if workers > 1 else None
    run = pool.map if pool is not None else map
    try:
        results = {
            name: list(
                run(
                    _orbit_job,
                    [(truth_dir, v.config, v.reward, s, predictive) for s in range(seeds)],
                )
            )
            for name, v in variants.items()
        }
        got_grasp = {
            name: sum(
                run(
                    _grasp_job,
                    [(truth_dir, v.config, v.reward, s, truth_edges) for s in range(seeds)],
                )
            )
            for name, v in variants.items()
            if grasp
        }
    finally:
        if pool is not None:
            pool.shutdown()
    base = next(iter(results))
    target = float(np.mean([o.curve[-1] for o in results[base]]))
    ll_target = float(np.mean([o.ll[-1] for o in results[base]]))
    head = [f"error @{k}" for k in CHECKPOINTS]
    head += [f"reaches {base}'s @500 ({target:.3f}) at", "all 64 by 300", "stops by 1000"]
    head += ["median stop", "error at stop"]
    head += [f"log-lik @{k}" for k in FORWARD_CHECKPOINTS]
    head += [f"log-lik reaches {base}'s @500 ({ll_target:.3f}) at"]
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
        lls = np.array([o.ll for o in outs])
        for k in FORWARD_CHECKPOINTS:
            j = k // FORWARD_EVERY - 1
            cells.append(f"{lls[:, j].mean():.3f} +/- {lls[:, j].std(ddof=1):.3f}")
        ll_hits = np.flatnonzero(lls.mean(axis=0) >= ll_target)
        cells.append(f"{(ll_hits[0] + 1) * FORWARD_EVERY}" if ll_hits.size else "never")
        if grasp:
            cells.append(f"{got_grasp[name]}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return (
        f"Offline world, {seeds} seeds (0..{seeds - 1}), counts are seeds of {seeds}; "
        f"log-likelihoods under the {predictive} edge density.\n\n" + "\n".join(lines) + "\n"
    )


def add_command(subparsers) -> None:
    parser = subparsers.add_parser(
        "offline", help="selection rules on the offline world", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--truth", type=Path, default=DEFAULT_DIR)
    parser.add_argument("--out", type=Path, default=Path("data/results/offline_rules.md"))
    parser.add_argument("--no-grasp", action="store_true")
    parser.add_argument(
        "--variants",
        nargs="+",
        metavar="NAME",
        help="variants of lab.variants to run, the first the baseline "
        f"(default: {', '.join(OFFLINE_VARIANTS)})",
    )
    parser.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    parser.add_argument(
        "--predictive",
        choices=PREDICTIVES,
        default="plugin",
        help="edge density of the scored forward model (analyze.forward_model; default plugin)",
    )
    parser.set_defaults(run=_main)


def _main(args) -> int:
    if args.seeds < 2:
        raise AtgError(f"--seeds must be >= 2, got {args.seeds}")
    if args.workers < 1:
        raise AtgError(f"--workers must be >= 1, got {args.workers}")
    try:
        variants = pick(args.variants) if args.variants else VARIANTS
    except ValueError as exc:
        raise AtgError(f"--variants: {exc}") from exc
    # TruthError: one line, exit 2
    text = study(args.truth, args.seeds, variants, not args.no_grasp, args.workers, args.predictive)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)
    return 0
