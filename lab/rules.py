"""The default learner against the paper's and random on real runs (docs/learner.md).

    python -m lab rules [--seeds 3] [--steps 300] [--checkpoints 100,300] [--workers 2]

Each variant of lab.variants is a learner config and reward; every variant runs the same seeds
(paired), ORBIT only, in the real world through the collector (through the executor of
analyze.trials.runner),
and is scored by model error against the ground truth. Complete runs already in --runs are reused.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np

from analyze.paper.stats import welch_p
from analyze.scores.error_trace import trace_run
from analyze.trials.runner import TrialSpec, collect_trial, decide, executor_for
from analyze.truth.ground_truth import DEFAULT_DIR, read_truth
from atglab.errors import AtgError
from atglab.views import DEFAULT_RUNS
from collect.settings import CollectConfig
from lab.variants import VARIANTS


def _slug(name: str) -> str:
    # Variant names are table labels ("plan (default)"); folder names keep to [a-z0-9.-].
    return re.sub(r"[^a-z0-9.]+", "-", name.lower()).strip("-")


@dataclasses.dataclass(frozen=True)
class Task:
    variant: str
    seed: int
    steps: int
    out: Path


def _run(task: Task) -> Path:
    """Collect (or reuse, or resume) one variant's run, by the same rules as Table I's trials."""
    variant = VARIANTS[task.variant]
    config = dataclasses.replace(CollectConfig(), learner=variant.config, reward=variant.reward)
    spec = TrialSpec(variant.config.policy, ("ORBIT",), task.seed, task.seed, task.steps, task.out)
    mode = decide(spec, config)
    if mode != "reuse":
        collect_trial(spec, config, mode)
    return task.out


def add_command(subparsers) -> None:
    parser = subparsers.add_parser(
        "rules",
        help="the default learner vs the paper's vs random on the simulator",
        description=__doc__.split("\n")[0],
    )
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--checkpoints", default="100,300")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--truth", type=Path, default=DEFAULT_DIR)
    parser.add_argument("--runs", type=Path, default=DEFAULT_RUNS)
    parser.add_argument("--out", type=Path, default=Path("data/results/rules.md"))
    parser.set_defaults(run=_main)


def _main(args) -> int:
    truth = read_truth(args.truth)  # a TruthError is an AtgError: one line, exit 2
    try:
        checkpoints = [int(v) for v in args.checkpoints.split(",")]
    except ValueError as exc:
        raise AtgError(f"--checkpoints {args.checkpoints!r}: {exc}") from None
    tasks = [
        Task(v, seed, args.steps, args.runs / f"rules-{_slug(v)}-seed{seed}")
        for v in VARIANTS
        for seed in range(1, args.seeds + 1)
    ]
    runs = list(executor_for(args.workers).map(_run, tasks))
    errors: dict[str, list[np.ndarray]] = {v: [] for v in VARIANTS}
    scored = [(task, trace_run(run, truth.orbit)[1]) for task, run in zip(tasks, runs, strict=True)]
    for task, trace in scored:
        errors[task.variant].append(trace.at("error", checkpoints))
    lines = [
        "| rule | " + " | ".join(f"error @{k} | p vs random @{k}" for k in checkpoints) + " |",
        "| --- |" + " --- | --- |" * len(checkpoints),
    ]
    base = np.array(errors["random"])
    for v in VARIANTS:
        e = np.array(errors[v])
        cells = []
        for j in range(len(checkpoints)):
            p = "-" if v == "random" else f"{welch_p(e[:, j], base[:, j]):.3g}"
            cells += [f"{e[:, j].mean():.3f} +/- {e[:, j].std(ddof=1):.3f}", p]
        lines.append(f"| {v} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)
    return 0
