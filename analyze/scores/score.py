"""`python -m analyze score RUN_DIR...`: any run scored against the truth of its object and actions.

Each run's experiences are replayed (analyze.scores.error_trace) against the ground truth of its
object and action set (analyze.truth.cache: found, or built on first use): the model error (rad,
analyze.scores.model_error) and the true transitions found after every `--every` actions and the
last, and the true transitions the run never made, by name. Markdown goes to the terminal;
`--csv FILE` writes one row per run and checkpoint, `--json FILE` everything, `--summary FILE`
the table over the runs per policy (analyze.scores.summary), also printed last.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from analyze.paper.stats import TableError, checkpoints_for
from analyze.scores.error_trace import (
    EdgeKey,
    RunInfo,
    TraceError,
    edge_name,
    read_run_info,
    trace_run,
)
from analyze.scores.lift_score import lift_score, markdown_lines
from analyze.scores.run_score import Checkpoint, RunScore
from analyze.scores.summary import summarise, summary_markdown
from analyze.trials.selection import check_truth
from analyze.truth.cache import cached_truth
from analyze.truth.ground_truth import (
    DEFAULT_DIR,
    Truth,
    TruthError,
    check_buildable,
    read_truth,
)
from analyze.truth.lift_truth import read_masses
from atglab.argtypes import positive_int
from atglab.errors import AtgError
from atglab.objects import DEFAULT_OBJECT
from atglab.parts import TableError as PartError
from atglab.parts import read_table, write_bytes_atomic

EVERY = 50


class ScoreError(AtgError, ValueError):
    """A run cannot be scored as asked; the message is one line."""


def run_object(info: RunInfo) -> str:
    """The catalogue object a run faced (its stored world config)."""
    world = info.config.get("world", {}) if isinstance(info.config, dict) else {}
    if world.get("catalogue"):
        raise ScoreError(
            f"{info.path}: the object comes from catalogue {world['catalogue']!r}; the ground "
            "truth is built for the built-in catalogue only, so pass --truth DIR"
        )
    return str(world.get("object") or DEFAULT_OBJECT)


def truth_for(
    info: RunInfo,
    truth: Path | None,
    root: Path,
    progress: bool,
    actions: tuple[str, ...] | None = None,
) -> tuple[Path, Truth]:
    """The truth a run is scored against: `truth` if given, else its object's and action set's
    (or that of `actions`, a part of the run's set)."""
    actions = actions or info.actions
    try:
        check_buildable(actions)
    except TruthError as exc:
        raise ScoreError(f"{info.path}: {exc}") from None
    obj = run_object(info)
    folder = truth if truth is not None else cached_truth(obj, actions, root, progress)
    try:
        found = read_truth(folder)
        summary = json.loads((Path(folder) / "summary.json").read_text())
    except (TruthError, OSError, ValueError) as exc:
        raise ScoreError(" ".join(str(exc).split())) from exc
    built = summary.get("object", DEFAULT_OBJECT) if isinstance(summary, dict) else None
    if built != obj:
        raise ScoreError(f"{folder}: ground truth of {built}, the run {info.run_id} faced {obj}")
    try:
        check_truth(found, actions)
    except TableError as exc:  # built without one of the run's actions
        raise ScoreError(f"{folder}: {exc}") from exc
    return Path(folder), found


def score_run(
    run_dir: Path,
    truth: Path | None = None,
    root: Path = DEFAULT_DIR,
    every: int = EVERY,
    progress: bool = True,
    truth_actions: tuple[str, ...] | None = None,
) -> RunScore:
    """Score one run; the trace keeps value snapshots at the checkpoints (for the report).
    `truth_actions` scores against the truth of that part of the run's action set."""
    info = read_run_info(run_dir)
    if info.steps_committed < 1:
        raise ScoreError(f"{run_dir}: run has no committed actions yet")
    folder, found = truth_for(info, truth, root, progress, truth_actions)
    true_edges = [(r["aspect_from"], r["action"], r["aspect_to"]) for r in found.edges.to_pylist()]
    points = checkpoints_for(info.steps_committed, every)
    try:
        _, trace = trace_run(run_dir, found.orbit, points, truth_edges=true_edges)
    except ValueError as exc:  # TraceError, or an experiences table with no rows
        raise ScoreError(f"{run_dir}: {' '.join(str(exc).split())}") from exc
    if not trace.reproduces_log:
        print(
            f"warning: {info.run_id}: the replay does not reproduce the logged reward/value "
            "(collected by other learner code?); the score uses the replay",
            file=sys.stderr,
        )
    if trace.n != points[-1]:
        raise ScoreError(
            f"{run_dir}: manifest commits {info.steps_committed} actions, the log has {trace.n}"
        )
    assert trace.error is not None and trace.truth_found is not None  # traced with truth
    assert trace.all_truth_found is not None
    checkpoints = tuple(
        Checkpoint(
            k,
            float(trace.error[k - 1]),
            int(trace.truth_found[k - 1]),
            int(trace.all_truth_found[k - 1]),
            int(trace.edges[k - 1]),
        )
        for k in points
    )
    order = made_in_order(run_dir)
    made = edge_counts(order)
    lift = None
    if "LIFT" in found.actions:
        try:
            masses = read_masses(folder)
        except TruthError as exc:
            raise ScoreError(" ".join(str(exc).split())) from exc
        lift = lift_score(masses, order, points, found.orbit, trace.final_orbit_means)
    return RunScore(
        run_id=info.run_id,
        run_dir=str(run_dir),
        policy=info.policy,
        seed=info.seed,
        object=run_object(info),
        actions=info.actions,
        status=info.status,
        steps=trace.n,
        stop_step=trace.stop_step,
        truth_dir=str(folder),
        truth_orbit_edges=len(found.orbit),
        truth_edges=len(true_edges),
        checkpoints=checkpoints,
        missing=tuple(e for e in true_edges if e not in made),
        unknown=tuple(sorted(set(made) - set(true_edges))),
        trace=trace,
        lift=lift,
    )


def made_in_order(run_dir: Path) -> list[EdgeKey]:
    """The run's transitions (s, a, s'), one per action, in order."""
    try:
        table = read_table(run_dir, "experiences")
    except PartError as exc:
        raise TraceError(" ".join(str(exc).split())) from exc
    columns = [table.column(c).to_pylist() for c in ("aspect_before", "action", "aspect_after")]
    return list(zip(*columns, strict=True))


def edge_counts(order: Sequence[EdgeKey]) -> dict[EdgeKey, int]:
    """(s, a, s') -> how often it was made, in order of first appearance."""
    counts: dict[EdgeKey, int] = {}
    for key in order:
        counts[key] = counts.get(key, 0) + 1
    return counts


def made_edges(run_dir: Path) -> dict[EdgeKey, int]:
    """(s, a, s') -> how often the run made that transition, in order of first appearance."""
    return edge_counts(made_in_order(run_dir))


# ------------------------------------------------------------------------------ output
def markdown(score: RunScore) -> str:
    stop = f"Algorithm 1 stopped it after {score.stop_step}" if score.stop_step else "no stop"
    lines = [
        f"## {score.run_id}",
        "",
        f"{score.policy}, seed {score.seed}, {score.object}, "
        f"{','.join(a.lower() for a in score.actions)}: {score.steps} actions ({score.status}, "
        f"{stop}); ground truth {score.truth_dir}: {score.truth_orbit_edges} ORBIT edges, "
        f"{score.truth_edges} transitions.",
        "",
        "| actions | model error (rad) | ORBIT edges found | transitions found | learned edges |",
        "| ---: | ---: | ---: | ---: | ---: |",
    ]
    for c in score.checkpoints:
        lines.append(
            f"| {c.actions} | {c.model_error:.3f} | {c.orbit_found} of {score.truth_orbit_edges} "
            f"| {c.found} of {score.truth_edges} | {c.learned} |"
        )
    if score.lift is not None:
        lines += markdown_lines(score.lift, [c.actions for c in score.checkpoints])
    lines += ["", f"Missing transitions ({len(score.missing)} of {score.truth_edges}):"]
    lines += [f"- {edge_name(e)}" for e in score.missing] or ["- none"]
    if score.unknown:
        lines += ["", f"Made but not in the ground truth ({len(score.unknown)}):"]
        lines += [f"- {edge_name(e)}" for e in score.unknown]
    return "\n".join(lines) + "\n"


CSV_FIELDS = (
    "run_id",
    "policy",
    "seed",
    "object",
    "actions",
    "actions_executed",
    "model_error",
    "orbit_found",
    "truth_orbit_edges",
    "found",
    "truth_edges",
    "learned_edges",
)


LIFT_CSV_FIELDS = ("found_mass_min", "truth_edges_mass_min")  # mass >= 1 %, lift truth only


def csv_text(scores: Sequence[RunScore]) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    lift = any(s.lift is not None for s in scores)  # the columns of the lift truth's score
    writer.writerow(CSV_FIELDS + (LIFT_CSV_FIELDS if lift else ()))
    for s in scores:
        for i, c in enumerate(s.checkpoints):
            extra: list[object] = []
            if lift:
                extra = ["", ""] if s.lift is None else [s.lift.heavy_found[i], s.lift.heavy_edges]
            writer.writerow(
                [s.run_id, s.policy, s.seed, s.object, ",".join(a.lower() for a in s.actions)]
                + [c.actions, f"{c.model_error:.6f}", c.orbit_found, s.truth_orbit_edges]
                + [c.found, s.truth_edges, c.learned]
                + extra
            )
    return out.getvalue()


def json_text(scores: Sequence[RunScore]) -> str:
    return json.dumps({"runs": [s.to_dict() for s in scores]}, indent=2) + "\n"


# ------------------------------------------------------------------------ the CLI
def add_truth_options(parser: argparse.ArgumentParser) -> None:
    """--truth, --truth-root, --every, --quiet: shared with `python -m analyze report`."""
    parser.add_argument(
        "--truth",
        type=Path,
        default=None,
        help="score against this ground-truth folder (default: the run's object and action "
        "set under --truth-root, built on first use)",
    )
    parser.add_argument(
        "--truth-root",
        type=Path,
        default=DEFAULT_DIR,
        help="where the ground truth per object and action set lives",
    )
    parser.add_argument(
        "--every",
        type=positive_int,
        default=EVERY,
        help="a checkpoint every this many actions, and the last",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def add_command(subparsers: argparse._SubParsersAction) -> None:
    """Register `score` with the `python -m analyze` parser."""
    parser = subparsers.add_parser(
        "score",
        help="model error and transitions found of any run(s) against the ground truth",
        description=__doc__.split("\n\n")[0],
    )
    parser.add_argument("run_dirs", nargs="+", type=Path, metavar="RUN_DIR", help="run folders")
    add_truth_options(parser)
    parser.add_argument(
        "--csv", type=Path, default=None, help="also write CSV here (default: none)"
    )
    parser.add_argument(
        "--json", type=Path, default=None, help="also write JSON here (default: none)"
    )
    parser.add_argument(
        "--summary",
        type=Path,
        default=None,
        help="also write the table over the runs here and print it last: per policy, true "
        "transitions found (of mass >= 1 %% against the lift truth) as mean (min-max) and the "
        "mean ORBIT error at each checkpoint (default: none)",
    )
    parser.set_defaults(run=_run)


def _run(args: argparse.Namespace) -> int:
    scores = [
        score_run(run_dir, args.truth, args.truth_root, args.every, not args.quiet)
        for run_dir in args.run_dirs
    ]
    summary = summary_markdown(summarise(scores)) if args.summary is not None else None
    print("\n".join(markdown(s) for s in scores), end="")
    if summary is not None:
        print("\n## Summary\n\n" + summary, end="")
        write_bytes_atomic(args.summary, summary.encode())
    if args.csv is not None:
        write_bytes_atomic(args.csv, csv_text(scores).encode())
    if args.json is not None:
        write_bytes_atomic(args.json, json_text(scores).encode())
    return 0
