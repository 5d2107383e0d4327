"""Compare learner variants on model error: a development study, rerunnable on any environment.

`compare(make_env, truth, ...)` runs every variant (lab.variants) for every seed from the same first
aspect and records the model error (analyze.scores.model_error) at each checkpoint. `make_env(seed)`
returns (first aspect, env) with `env(aspect, action, rho) -> aspect`; today that is the geometric
stand-in (lab.standin) or the offline world. `python -m lab compare` prints the stand-in table.
"""

from __future__ import annotations

import statistics
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from analyze.paper.stats import welch_p
from analyze.scores.model_error import model_error
from atglab.argtypes import positive_int
from atglab.schemas import EXPERIENCES
from lab.variants import VARIANTS, Variant
from learn import REWARDS, Learner, closed_loop, experience_row

Env = Callable[[str, str, np.ndarray], str]
EnvFactory = Callable[[int], tuple[str, Env]]


def rollout(
    learner: Learner, env: Env, aspect: str, steps: int, run_id: str = "standin"
) -> pa.Table:
    """Run `steps` select/act/update cycles and return them as an experiences table."""
    # A stand-in's move always completes (its controller converges by construction); no
    # object-centre estimate. Time is one simulated second per action.
    rows = [
        experience_row(
            run_id,
            t.step,
            t.selection,
            t.before,
            t.after,
            t.update,
            (t.step, t.step + 1),
            True,
            None,
        )
        for t in closed_loop(learner, env, aspect, steps)
    ]
    return pa.Table.from_pylist(rows, schema=EXPERIENCES)


@dataclass(frozen=True)
class Result:
    variant: str
    seed: int
    steps: int
    error: float
    edges: int  # ORBIT edges discovered


def compare(
    make_env: EnvFactory,
    truth: Mapping[tuple[str, str], float],
    checkpoints: Sequence[int] = (100, 300),
    seeds: Sequence[int] = range(5),
    variants: Mapping[str, Variant] | None = None,
    reward: str | None = None,
) -> list[Result]:
    """Model error of each variant at each checkpoint (number of actions) for each seed; each
    variant learns with its own reward unless `reward` names one for all."""
    variants = VARIANTS if variants is None else variants
    results = []
    for name, variant in variants.items():
        for seed in seeds:
            aspect, env = make_env(seed)
            learner = Learner(
                variant.config, reward=reward or variant.reward, actions=("ORBIT",), seed=seed
            )
            done = 0
            for stop in sorted(checkpoints):
                table = rollout(learner, env, aspect, stop - done)
                aspect, done = table.column("aspect_after")[-1].as_py(), stop
                means = learner.model.atg.orbit_means()
                results.append(Result(name, seed, stop, model_error(means, truth), len(means)))
    return results


def format_table(results: Sequence[Result], baseline: str = "random") -> str:
    """Markdown: per variant and checkpoint, model error mean +/- std, mean ORBIT edges
    discovered, and Welch's t-test p-value of the error against `baseline`."""

    def pick(variant: str, steps: int, field: str) -> list[float]:
        return [getattr(r, field) for r in results if r.variant == variant and r.steps == steps]

    variants = list(dict.fromkeys(r.variant for r in results))
    checkpoints = sorted({r.steps for r in results})
    head = [f"{what} @{c}" for c in checkpoints for what in ("error", "edges", "p")]
    lines = ["| variant | " + " | ".join(head) + " |", "| --- " * (1 + len(head)) + "|"]
    for v in variants:
        cells = []
        for c in checkpoints:
            e = pick(v, c, "error")
            sd = statistics.stdev(e) if len(e) > 1 else 0.0
            cells += [
                f"{statistics.fmean(e):.3f} +/- {sd:.3f}",
                f"{statistics.fmean(pick(v, c, 'edges')):.1f}",
            ]
            if v == baseline or len(e) < 2:
                cells.append("-")
            else:
                cells.append(f"{welch_p(np.array(e), np.array(pick(baseline, c, 'error'))):.2g}")
        lines.append(f"| {v} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def add_command(subparsers) -> None:
    parser = subparsers.add_parser(
        "compare", help="the default learner vs the paper's vs random on the geometric stand-in"
    )
    parser.add_argument(
        "--steps",
        type=positive_int,
        nargs="+",
        default=[100, 300],
        help="checkpoints in actions: the model error after each",
    )
    parser.add_argument(
        "--seeds", type=positive_int, default=5, help="seeds per variant: 0 .. SEEDS-1"
    )
    parser.add_argument(
        "--reward",
        default=None,
        choices=list(REWARDS),
        help="one reward for all variants (default: each variant's own)",
    )
    parser.set_defaults(run=lambda args: main(args.steps, args.seeds, args.reward))


def main(
    checkpoints: Sequence[int] = (100, 300), n_seeds: int = 5, reward: str | None = None
) -> int:
    from lab.standin import ground_truth, make_standin

    results = compare(make_standin, ground_truth(), checkpoints, range(n_seeds), reward=reward)
    print(f"geometric stand-in, ORBIT only, reward {reward or 'per variant'}, {n_seeds} seeds")
    print(format_table(results))
    return 0
