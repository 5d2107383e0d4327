"""Which ground-truth transitions runs found within a budget (the ORBIT+GRASP completeness target).

    python -m lab completeness RUN_DIR... [--truth data/ground_truth] [--steps 400] [--csv FILE]

For each run: the true transitions (aspect_from, action, aspect_to) its `experiences` show within
the first `steps` actions, the count without the rare holds (`lab.offline_study.rare_holds`: the
two-face views' GRASPs into their grasp aspect and those RELEASEs, a world limit, docs/world.md),
and the common transitions it missed. One CSV row per run with `--csv`.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from analyze.truth.ground_truth import DEFAULT_DIR, read_truth
from analyze.truth.offline_world import load
from atglab.errors import AtgError
from atglab.parts import read_table
from lab.offline_study import _truth_edges, rare_holds

Edge = tuple[str, str, str]
CSV_HEAD = ("run", "steps", "found", "truth", "common_found", "common", "missed_common")


@dataclass(frozen=True)
class Found:
    run: str
    found: int  # true transitions seen within the budget
    common_found: int  # ... not counting the rare holds
    missed_common: tuple[Edge, ...]  # common true transitions not seen


def found(
    run: str, rows: Iterable[dict], truth: Sequence[Edge], rare: set[Edge], steps: int
) -> Found:
    """Count a run's `experiences` rows (step < steps) against the true transitions."""
    seen = {(r["aspect_before"], r["action"], r["aspect_after"]) for r in rows if r["step"] < steps}
    hit = [k for k in truth if k in seen]
    missed = tuple(k for k in truth if k not in seen and k not in rare)
    return Found(run, len(hit), sum(k not in rare for k in hit), missed)


def add_command(subparsers) -> None:
    parser = subparsers.add_parser(
        "completeness",
        help="true transitions runs found within a budget",
        description=__doc__.split("\n")[0],
    )
    parser.add_argument(
        "run_dirs", nargs="+", type=Path, metavar="RUN_DIR", help="run folders (their experiences)"
    )
    parser.add_argument(
        "--truth", type=Path, default=DEFAULT_DIR, help="ground-truth folder (analyze ground-truth)"
    )
    parser.add_argument("--steps", type=int, default=400, help="budget in actions")
    parser.add_argument("--csv", type=Path, help="write one row per run here")
    parser.set_defaults(run=_main)


def _main(args) -> int:
    if args.steps < 1:
        raise AtgError(f"--steps must be >= 1, got {args.steps}")
    truth = _truth_edges(read_truth(args.truth))  # TruthError: one line, exit 2
    rare = rare_holds(load(args.truth), truth)
    got = [
        found(run.name, read_table(run, "experiences").to_pylist(), truth, rare, args.steps)
        for run in args.run_dirs
    ]
    common = len(truth) - len(rare)
    print(f"| run | found of {len(truth)} | common found of {common} | common missed |")
    print("|---|---|---|---|")
    for f in got:
        missed = "; ".join(f"{a} {act} -> {b}" for a, act, b in f.missed_common)
        print(f"| {f.run} | {f.found} | {f.common_found} | {missed} |")
    complete = sum(f.found == len(truth) for f in got)
    print(
        f"\nall {len(truth)}: {complete} of {len(got)}; all {common} common: "
        f"{sum(not f.missed_common for f in got)} of {len(got)}"
    )
    if args.csv:
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        with args.csv.open("w", newline="") as out:
            w = csv.writer(out)
            w.writerow(CSV_HEAD)
            for f in got:
                missed = "; ".join(f"{a} {act} -> {b}" for a, act, b in f.missed_common)
                w.writerow([f.run, args.steps, f.found, len(truth), f.common_found, common, missed])
    return 0
