"""Table I (paper, Results): model error of the proposed learner vs random exploration.

For each checkpoint |A| (actions executed: 50, 100, ..., 500), the model error of every trial's
ATG against ground truth, mean +/- sample std (ddof = 1) per policy, and Welch's t-test p-value
(`scipy.stats.ttest_ind(equal_var=False)`) between the two policies. Model error is about ORBIT
edge means (analyze.model_error), also for runs that could GRASP. Runs that stopped early by
Algorithm 1 keep their final model at later checkpoints (analyze.error_trace).

`python -m analyze table` runs (or reuses) the trials and writes, under --out:
- table_i.md: the table as the paper lays it out (|A|, p-value, Proposed, Rand+Memorize);
- table_i.csv: the same numbers, one row per checkpoint (also dvc's model-error plot);
- model_error.csv: one row per run and checkpoint (error, ORBIT edges, truth edges found);
- table_metrics.json: the headline numbers for `dvc metrics` (docs/results.md lists them).
Exit 0 done; 2 bad input (one line on stderr): missing ground truth, ground truth built without
the runs' actions, runs mixing action sets, runs that clash with the plan.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, cast

import numpy as np
from scipy.stats import ttest_ind

from analyze import trials as trials_mod
from analyze.error_trace import RunInfo, RunTrace, TraceError, read_run_info, trace_run
from atglab.errors import cli_main
from atglab.parts import write_bytes_atomic
from atglab.seeding import Stream, make_rng
from collect.settings import DEFAULT_STEPS

PROPOSED, BASELINE = "imsl", "random"
LABELS = {PROPOSED: "Proposed", BASELINE: "Rand+Memorize"}
DEFAULT_TRUTH = Path("data/ground_truth")
DEFAULT_OUT = Path("data/results")


class TruthLike(Protocol):
    """What the table needs of ground truth (analyze.ground_truth.Truth has it)."""

    # Read-only members, so the frozen Truth dataclass (and its dict) fit.
    @property
    def orbit(self) -> Mapping[tuple[str, str], float]: ...
    @property
    def actions(self) -> tuple[str, ...]: ...


class TableError(ValueError):
    """The inputs cannot make a table; the message is one line."""


@dataclass(frozen=True, eq=False)
class PolicyErrors:
    """One policy's trials at the table's checkpoints; arrays are (trials, checkpoints)."""

    policy: str
    run_ids: tuple[str, ...]
    error: np.ndarray
    orbit_edges: np.ndarray
    truth_found: np.ndarray
    stop_steps: tuple[int | None, ...]  # Algorithm 1's stop, None if the run used its budget
    # Forward-model scores at the checkpoints (analyze.forward_model), e.g. "orbit_ll":
    # (trials, checkpoints) each; empty when traced without held-out queries.
    forward: dict[str, np.ndarray] = field(default_factory=dict)
    # Model error after every action 1..budget (trials, budget), for the sample-efficiency ratio.
    curves: np.ndarray | None = None
    # At Algorithm 1's stop (or the run's last action): error, truth edges found (all action
    # types), per trial.
    stop_error: tuple[float, ...] = ()
    stop_truth_found: tuple[int, ...] = ()  # -1: traced without the full truth edge set
    all_truth_found: np.ndarray | None = None  # (trials, checkpoints), every action type

    def __post_init__(self) -> None:
        shape = (len(self.run_ids), self.error.shape[1] if self.error.ndim == 2 else -1)
        if self.error.ndim != 2 or self.error.shape[0] == 0:
            raise ValueError("PolicyErrors needs a (trials, checkpoints) error array")
        if any(a.shape != shape for a in (self.error, self.orbit_edges, self.truth_found)):
            raise ValueError("PolicyErrors arrays must be (trials, checkpoints)")
        if len(self.stop_steps) != shape[0]:
            raise ValueError("PolicyErrors needs one stop step per trial")


@dataclass(frozen=True)
class TableRow:
    actions: int  # |A|, the checkpoint
    p_value: float  # NaN when undefined (fewer than 2 trials, or no variance in either group)
    proposed_mean: float
    proposed_std: float
    baseline_mean: float
    baseline_std: float


@dataclass(frozen=True, eq=False)
class TableI:
    checkpoints: tuple[int, ...]
    action_set: tuple[str, ...]
    truth_edges: int  # ground-truth ORBIT edges the error is averaged over
    proposed: PolicyErrors
    baseline: PolicyErrors

    @property
    def rows(self) -> list[TableRow]:
        return [
            TableRow(
                k,
                welch_p(self.proposed.error[:, j], self.baseline.error[:, j]),
                *_mean_std(self.proposed.error[:, j]),
                *_mean_std(self.baseline.error[:, j]),
            )
            for j, k in enumerate(self.checkpoints)
        ]


# ---------------------------------------------------------------------- the pure part
def checkpoints_for(steps: int, every: int) -> tuple[int, ...]:
    """every, 2 every, ... up to `steps`, and `steps` itself (the budget is always a row)."""
    if steps < 1 or every < 1:
        raise ValueError("steps and every must be >= 1")
    points = list(range(every, steps + 1, every))
    if not points or points[-1] != steps:
        points.append(steps)
    return tuple(points)


def welch_p(a: np.ndarray, b: np.ndarray) -> float:
    """Welch's t-test p-value; NaN where it is undefined instead of a warning."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(a) < 2 or len(b) < 2 or (np.ptp(a) == 0 and np.ptp(b) == 0):
        return math.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(ttest_ind(a, b, equal_var=False).pvalue)


def _mean_std(x: np.ndarray) -> tuple[float, float]:
    return float(np.mean(x)), float(np.std(x, ddof=1)) if len(x) > 1 else math.nan


def check_action_sets(infos: Sequence[RunInfo]) -> tuple[str, ...]:
    """The one action set of all `infos`; TableError naming a run of each set if they mix."""
    sets: dict[tuple[str, ...], str] = {}
    for info in infos:
        sets.setdefault(info.actions, info.run_id)
    if len(sets) > 1:
        shown = "; ".join(f"{trials_mod.action_set_name(a)} (e.g. {r})" for a, r in sets.items())
        raise TableError(f"runs mix action sets: {shown}; a table compares one action set")
    if not sets:
        raise TableError("no runs")
    return next(iter(sets))


def check_truth(truth: TruthLike, actions: Sequence[str]) -> None:
    """Ground truth must have been built with (at least) the runs' actions and have edges."""
    missing = [a for a in actions if a not in truth.actions]
    if missing:
        raise TableError(
            f"ground truth was built for {trials_mod.action_set_name(truth.actions)}, the runs "
            f"use {trials_mod.action_set_name(actions)}; rebuild it with python -m analyze "
            f"ground-truth --actions {trials_mod.action_set_name(actions)}"
        )
    if not truth.orbit:
        raise TableError("ground truth has no ORBIT edges")


def policy_errors(
    policy: str, traces: Sequence[RunTrace], checkpoints: Sequence[int]
) -> PolicyErrors:
    if not traces:
        raise TableError(f"no {policy} runs")
    names = sorted(set.intersection(*(set(t.forward) for t in traces)))
    last = checkpoints[-1]
    return PolicyErrors(
        forward={
            name: np.array([t.at(name, checkpoints) for t in traces], dtype=float) for name in names
        },
        curves=np.array([t.curve("error", last) for t in traces], dtype=float),
        # Traces scored against truth (the curves above need it too): the error series exists.
        stop_error=tuple(float(cast(np.ndarray, t.error)[-1]) for t in traces),
        stop_truth_found=tuple(
            int(t.all_truth_found[-1]) if t.all_truth_found is not None else -1 for t in traces
        ),
        all_truth_found=np.array(
            [t.at("all_truth_found", checkpoints) for t in traces]
            if all(t.all_truth_found is not None for t in traces)
            else np.zeros((0, len(checkpoints))),
            dtype=float,
        ),
        policy=policy,
        run_ids=tuple(t.run_id for t in traces),
        error=np.array([t.at("error", checkpoints) for t in traces], dtype=float),
        orbit_edges=np.array([t.at("orbit_edges", checkpoints) for t in traces], dtype=float),
        truth_found=np.array([t.at("truth_found", checkpoints) for t in traces], dtype=float),
        stop_steps=tuple(t.stop_step for t in traces),
    )


def build_table(
    traces: Mapping[str, Sequence[RunTrace]],
    checkpoints: Sequence[int],
    action_set: tuple[str, ...],
    truth_edges: int,
) -> TableI:
    """Table I from traced runs grouped by policy (traced with truth)."""
    try:
        return TableI(
            tuple(checkpoints),
            action_set,
            truth_edges,
            policy_errors(PROPOSED, traces.get(PROPOSED, ()), checkpoints),
            policy_errors(BASELINE, traces.get(BASELINE, ()), checkpoints),
        )
    except TraceError as exc:
        raise TableError(str(exc)) from exc


def _p_text(p: float) -> str:
    if math.isnan(p):
        return "n/a"
    return f"{p:.4f}" if p >= 1e-4 else f"{p:.1e}"


def _pm(mean: float, std: float) -> str:
    return f"{mean:.4f} ± {'n/a' if math.isnan(std) else f'{std:.4f}'}"


def to_markdown(table: TableI) -> str:
    n_p, n_b = len(table.proposed.run_ids), len(table.baseline.run_ids)
    head = (
        f"**Table I.** Model error (rad) after |A| actions: mean ± std over {n_p} "
        f"({LABELS[PROPOSED]}, imsl) and {n_b} ({LABELS[BASELINE]}, random) trials, action "
        f"set {{{', '.join(table.action_set)}}}, against {table.truth_edges} ground-truth "
        f"ORBIT edges; p-value: Welch's t-test."
    )
    lines = [
        head,
        "",
        f"| \\|A\\| | p-value | {LABELS[PROPOSED]} | {LABELS[BASELINE]} |",
        "| ---: | ---: | ---: | ---: |",
    ]
    for row in table.rows:
        lines.append(
            f"| {row.actions} | {_p_text(row.p_value)} | "
            f"{_pm(row.proposed_mean, row.proposed_std)} | "
            f"{_pm(row.baseline_mean, row.baseline_std)} |"
        )
    lines += ["", _edges_note(table), _stop_note(table.proposed)]
    return "\n".join(lines) + "\n"


def _edges_note(table: TableI) -> str:
    last = table.checkpoints[-1]
    parts = [
        f"{LABELS[p.policy]} {p.truth_found[:, -1].mean():.1f} "
        f"(of {p.orbit_edges[:, -1].mean():.1f} learned)"
        for p in (table.proposed, table.baseline)
    ]
    return (
        f"Ground-truth ORBIT edges discovered after {last} actions (mean over trials): "
        f"{'; '.join(parts)}, of {table.truth_edges}."
    )


def _stop_note(p: PolicyErrors) -> str:
    stops = [s for s in p.stop_steps if s is not None]
    if not stops:
        return f"No {p.policy} run stopped early (Algorithm 1's every f < epsilon)."
    return (
        f"{len(stops)} of {len(p.stop_steps)} {p.policy} runs stopped early by Algorithm 1 "
        f"(after {', '.join(map(str, stops))} actions); their final model is carried "
        f"forward to later checkpoints."
    )


def to_csv(table: TableI) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(
        [
            "actions",
            "p_value",
            "imsl_mean",
            "imsl_std",
            "random_mean",
            "random_std",
            "imsl_trials",
            "random_trials",
            *(f"{p}_{name}" for name in _forward_names(table) for p in (PROPOSED, BASELINE)),
        ]
    )
    for j, row in enumerate(table.rows):
        writer.writerow(
            [
                row.actions,
                _num(row.p_value),
                _num(row.proposed_mean),
                _num(row.proposed_std),
                _num(row.baseline_mean),
                _num(row.baseline_std),
                len(table.proposed.run_ids),
                len(table.baseline.run_ids),
                *(
                    _num(float(np.mean(p.forward[name][:, j])))
                    for name in _forward_names(table)
                    for p in (table.proposed, table.baseline)
                ),
            ]
        )
    return out.getvalue()


def _forward_names(table: TableI) -> list[str]:
    """Forward-model series both policies have (mean log-likelihood and KL per action type)."""
    return sorted(set(table.proposed.forward) & set(table.baseline.forward))


def runs_csv(table: TableI) -> str:
    """Long form: one row per run and checkpoint."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["policy", "run_id", "actions", "error", "orbit_edges", "truth_edges_found"])
    for p in (table.proposed, table.baseline):
        for i, run_id in enumerate(p.run_ids):
            for j, k in enumerate(table.checkpoints):
                writer.writerow(
                    [
                        p.policy,
                        run_id,
                        k,
                        _num(p.error[i, j]),
                        int(p.orbit_edges[i, j]),
                        int(p.truth_found[i, j]),
                    ]
                )
    return out.getvalue()


def _num(x: float) -> str:
    return "" if math.isnan(x) else repr(float(x))


def _json_num(x: float) -> float | None:
    return None if math.isnan(x) else round(float(x), 6)


def metrics(table: TableI) -> dict:
    """Headline numbers: final error, p-values, sample efficiency, edges discovered."""
    rows = table.rows
    final = rows[-1]
    # Sample efficiency: how soon imsl is as good, on average, as random is at the budget.
    match = next((r.actions for r in rows if r.proposed_mean <= final.baseline_mean), None)

    def policy_block(p: PolicyErrors, mean: float, std: float) -> dict:
        stops = [s for s in p.stop_steps if s is not None]
        return {
            "trials": len(p.run_ids),
            "error_mean": _json_num(mean),
            "error_std": _json_num(std),
            "orbit_edges_mean": _json_num(p.orbit_edges[:, -1].mean()),
            "truth_edges_found_mean": _json_num(p.truth_found[:, -1].mean()),
            "stopped_early": len(stops),
        }

    blocks: dict[str, Any] = {
        "action_set": trials_mod.action_set_name(table.action_set),
        "actions": final.actions,
        "truth_orbit_edges": table.truth_edges,
        "imsl": policy_block(table.proposed, final.proposed_mean, final.proposed_std),
        "random": policy_block(table.baseline, final.baseline_mean, final.baseline_std),
        "p_value": _json_num(final.p_value),
        "p_values": {str(r.actions): _json_num(r.p_value) for r in rows},
        "sample_efficiency": {
            "random_error_at_budget": _json_num(final.baseline_mean),
            "imsl_actions_to_match": match,  # null: imsl never got there within the budget
            "speedup": _json_num(final.actions / match) if match else None,
        },
    }
    blocks["sample_efficiency"].update(sample_efficiency(table))
    blocks["forward_model"] = forward_metrics(table)
    blocks["stop"] = stop_metrics(table.proposed)
    return blocks


BOOTSTRAP = 2000  # resamples of the paired trials


def first_match(curve: np.ndarray, target: float) -> int | None:
    """Actions after which the mean error curve first falls to `target` (None: never)."""
    hits = np.flatnonzero(curve <= target)
    return int(hits[0]) + 1 if hits.size else None


def efficiency_ratio(proposed: np.ndarray, baseline: np.ndarray) -> float:
    """budget / the actions imsl's mean error needs to reach random's mean error at the budget
    (per action, not per checkpoint); 0 when imsl never gets there within the budget."""
    budget = baseline.shape[1]
    k = first_match(proposed.mean(axis=0), float(baseline[:, -1].mean()))
    return budget / k if k else 0.0


def sample_efficiency(table: TableI, seed: int = 0) -> dict:
    """The per-action sample-efficiency ratio and its bootstrap 95% interval.

    Trials are resampled with replacement, the same indices for both policies when they have
    the same number of trials (trial k of each faced the same world: a paired design),
    `BOOTSTRAP` times, with the analysis' own seeded stream.
    """
    a, b = table.proposed.curves, table.baseline.curves
    if a is None or b is None or a.shape[1] != b.shape[1]:
        return {}
    rng = make_rng(seed, Stream.BOOTSTRAP)
    paired = len(a) == len(b)
    ratios = np.empty(BOOTSTRAP)
    for i in range(BOOTSTRAP):
        ia = rng.integers(len(a), size=len(a))
        ib = ia if paired else rng.integers(len(b), size=len(b))
        ratios[i] = efficiency_ratio(a[ia], b[ib])
    k = first_match(a.mean(axis=0), float(b[:, -1].mean()))
    low, high = np.percentile(ratios, [2.5, 97.5])
    return {
        "imsl_actions_to_match_per_action": k,
        "ratio": _json_num(efficiency_ratio(a, b)),
        "ratio_ci95": [_json_num(low), _json_num(high)],
        "bootstrap": {"resamples": BOOTSTRAP, "paired": paired, "seed": seed},
    }


def forward_metrics(table: TableI) -> dict:
    """Held-out log-likelihood and KL per policy at each checkpoint (mean over trials)."""
    out: dict = {}
    for p in (table.proposed, table.baseline):
        for name, values in p.forward.items():
            out.setdefault(name, {})[p.policy] = {
                str(k): _json_num(float(np.mean(values[:, j])))
                for j, k in enumerate(table.checkpoints)
            }
    return out


def stop_metrics(p: PolicyErrors) -> dict:
    """Algorithm 1's stop: how many runs stopped, when, and the model they stopped with."""
    stops = [s for s in p.stop_steps if s is not None]
    return {
        "stopped": len(stops),
        "trials": len(p.run_ids),
        "stop_steps": list(p.stop_steps),
        "error_at_stop": [_json_num(e) for e in p.stop_error],
        "truth_edges_found_at_stop": list(p.stop_truth_found),
    }


def write_outputs(table: TableI, out_dir: Path) -> list[Path]:
    out_dir = Path(out_dir)
    files = {
        "table_i.md": to_markdown(table),
        "table_i.csv": to_csv(table),
        "model_error.csv": runs_csv(table),
        "table_metrics.json": json.dumps(metrics(table), indent=2) + "\n",
    }
    for name, text in files.items():
        write_bytes_atomic(out_dir / name, text.encode())
    written = [out_dir / name for name in files]
    if _forward_names(table):
        written.append(forward_figure(table, out_dir / "forward_model.png"))
    return written


def forward_figure(table: TableI, path: Path) -> Path:
    """Held-out log-likelihood and KL of the learned forward model vs actions, mean +/- std."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = _forward_names(table)
    kinds = [n for n in names if n.endswith("_ll")] + [n for n in names if n.endswith("_kl")]
    fig, axes = plt.subplots(1, len(kinds), figsize=(4.2 * len(kinds), 3.6), layout="constrained")
    axes = np.atleast_1d(axes)
    x = np.array(table.checkpoints)
    for ax, name in zip(axes, kinds, strict=True):
        for p, colour in ((table.proposed, "tab:blue"), (table.baseline, "tab:orange")):
            y = p.forward[name]
            mean, std = y.mean(axis=0), y.std(axis=0, ddof=1) if len(y) > 1 else 0 * y[0]
            ax.plot(x, mean, color=colour, label=f"{LABELS[p.policy]} ({len(y)})")
            ax.fill_between(x, mean - std, mean + std, color=colour, alpha=0.2)
        action, kind = name.split("_")
        what = "held-out log-likelihood (nats)" if kind == "ll" else "KL(truth || model) (nats)"
        ax.set_title(f"{action.upper()}: {what}", fontsize=9)
        ax.set_xlabel("actions")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ------------------------------------------------------------------------ the CLI
def add_command(subparsers: argparse._SubParsersAction) -> None:
    """Register `table` with the `python -m analyze` parser."""
    parser = subparsers.add_parser(
        "table",
        help="Table I: model error of imsl vs random (runs or reuses the trials)",
        description=__doc__.split("\n\n")[0],
    )
    trials_mod.add_trial_options(parser)
    add_evaluation_options(parser)
    parser.add_argument(
        "--actions",
        type=trials_mod.parse_action_set,
        default=None,
        help="action set of the runs: orbit (default) or orbit,grasp",
    )
    parser.add_argument(
        "--imsl-steps",
        type=trials_mod.positive_int,
        default=None,
        help="budget of the imsl runs (default: --steps); a larger one lets Algorithm 1 stop "
        "them on its own, the table still reads --steps actions",
    )
    parser.add_argument(
        "--run-dirs",
        type=Path,
        nargs="+",
        default=None,
        metavar="RUN_DIR",
        help="tabulate these runs instead of planning trials (implies "
        "--reuse-only; policy and action set from their manifests)",
    )
    parser.set_defaults(run=_run_command)


def add_evaluation_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--truth",
        type=Path,
        default=DEFAULT_TRUTH,
        help=f"ground-truth folder (default: {DEFAULT_TRUTH})",
    )
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default: {DEFAULT_OUT})"
    )
    parser.add_argument(
        "--every",
        type=trials_mod.positive_int,
        default=50,
        help="checkpoint spacing in actions (default: 50)",
    )


def read_truth_checked(path: Path, actions: Sequence[str]) -> TruthLike:
    """Ground truth from `path`, checked against the action set; TableError if unusable."""
    from analyze.ground_truth import TruthError, read_truth

    try:
        truth = read_truth(path)
    except TruthError as exc:
        raise TableError(" ".join(str(exc).split())) from exc
    check_truth(truth, actions)
    return truth


def forward_queries(path: Path, actions: Sequence[str]) -> list:
    """Held-out ground-truth queries for the forward-model measure; none if the ground truth
    folder lacks the aspect map (older builds)."""
    from analyze.forward_model import grasp_queries, orbit_queries
    from analyze.ground_truth import TruthError
    from analyze.offline_world import load

    try:
        data = load(path)
    except TruthError:
        return []
    queries = [orbit_queries(data)]
    grasp = grasp_queries(data) if "GRASP" in actions else None
    return queries + ([grasp] if grasp is not None else [])


def explicit_runs(run_dirs: Sequence[Path]) -> list[RunInfo]:
    infos = []
    for run_dir in run_dirs:
        try:
            info = read_run_info(run_dir)
        except TraceError as exc:
            raise TableError(str(exc)) from exc
        if info.status != "complete":
            raise TableError(f"{run_dir}: run is {info.status}, not complete")
        infos.append(info)
    return infos


def trace_by_policy(
    infos: Sequence[RunInfo],
    truth: TruthLike | None,
    snapshot_at: Sequence[int] = (),
    forward: Sequence = (),
) -> dict[str, list[RunTrace]]:
    """Trace every run (in the given order), grouped by policy; `forward` are held-out queries
    (analyze.forward_model) to score the learned forward model on."""
    grouped: dict[str, list[RunTrace]] = {}
    orbit = truth.orbit if truth is not None else None
    edges = getattr(truth, "edges", None)
    truth_edges = (
        {(r["aspect_from"], r["action"], r["aspect_to"]) for r in edges.to_pylist()}
        if edges is not None
        else None
    )
    for info in infos:
        try:
            _, trace = trace_run(info.path, orbit, snapshot_at, forward, truth_edges)
        except TraceError as exc:
            raise TableError(str(exc)) from exc
        if not trace.reproduces_log:
            print(
                f"warning: {info.run_id}: replay does not reproduce the logged reward/value "
                f"(collected by other learner code?); the table uses the replay",
                file=sys.stderr,
            )
        grouped.setdefault(info.policy, []).append(trace)
    return grouped


def _run_command(args: argparse.Namespace) -> int:
    # An OSError (an --out that is a file, a full disk) is one line and exit 2 too.
    return cli_main("analyze table", lambda _: _table_command(args))


def _table_command(args: argparse.Namespace) -> int:
    try:
        if args.run_dirs:
            infos = explicit_runs(args.run_dirs)
            actions = check_action_sets(infos)
            if args.actions is not None and args.actions != actions:
                raise TableError(
                    f"--actions {trials_mod.action_set_name(args.actions)} but the "
                    f"runs use {trials_mod.action_set_name(actions)}"
                )
            budgets = sorted({i.steps for i in infos})
            steps = args.steps or budgets[0]
        else:
            actions = args.actions or trials_mod.ACTION_SETS["orbit"]
            steps = args.steps or DEFAULT_STEPS
        truth = read_truth_checked(args.truth, actions)  # before any (long) collection
        if not args.run_dirs:
            imsl_steps = getattr(args, "imsl_steps", None) or steps
            if imsl_steps < steps:
                raise TableError(f"--imsl-steps {imsl_steps} is below --steps {steps}")
            per_policy = {PROPOSED: imsl_steps, BASELINE: steps}
            runs = trials_mod.trial_runs_from_args(args, (PROPOSED, BASELINE), actions, per_policy)
            infos = [read_run_info(r.run_dir) for r in runs]
            check_action_sets(infos)  # reused folders could hold anything
        checkpoints = checkpoints_for(steps, args.every)
        forward = forward_queries(args.truth, actions)
        table = build_table(
            trace_by_policy(infos, truth, forward=forward), checkpoints, actions, len(truth.orbit)
        )
        written = write_outputs(table, args.out)
    except (TableError, trials_mod.TrialError, TraceError) as exc:
        print(f"analyze table: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    print(to_markdown(table))
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
