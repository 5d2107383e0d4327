"""The paper's figures from traced runs, as PNG (matplotlib, Agg backend).

`python -m analyze figures` runs (or reuses) the ORBIT trials of both policies, the run folders
`table` uses, and the ORBIT+GRASP trials of imsl, and draws fig2_q_heatmaps.png (Fig. 2),
fig3_log_reward.png (Fig. 3), fig4_orbit_vs_grasp.png (Fig. 4) and fig5_model_error.png; an imsl
run that stopped early keeps its final model (docs/results.md). Given run folders of both
policies for every action set (ORBIT+GRASP+LIFT+PLACE too) it also draws fig4_action_sets.png
(analyze.paper.action_sets); otherwise one line says why not.
"""

from __future__ import annotations

import argparse
import math
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from analyze.paper import action_sets
from analyze.paper.action_sets import Panel
from analyze.paper.stats import BASELINE, LABELS, PROPOSED, TableError, checkpoints_for
from analyze.scores.error_trace import EdgeKey, RunTrace, TraceError, read_run_info
from analyze.trials import options as cli_options
from analyze.trials.plan import action_set_name
from analyze.trials.selection import TruthLike, explicit_runs, read_truth_checked, trace_by_policy
from atglab.argtypes import non_negative_int
from collect.settings import ACTION_SETS, DEFAULT_STEPS

FILES = {
    "fig2": "fig2_q_heatmaps.png",
    "fig3": "fig3_log_reward.png",
    "fig4": "fig4_orbit_vs_grasp.png",
    "fig5": "fig5_model_error.png",
}
ORBIT = ACTION_SETS["orbit"]
ORBIT_GRASP = ACTION_SETS["orbit,grasp"]
Q_RANGE = (0.01, 1.0)  # the paper's heatmap range
REWARD_FLOOR = 1e-8
COLOURS = {PROPOSED: "tab:blue", BASELINE: "tab:orange", "grasp": "tab:green"}
TOTAL_STYLES = ("--", "-.")  # the ground truth's totals in fig4_action_sets.png
DPI = 130


def _pyplot():
    import matplotlib  # lazily: it adds 0.3 s to the start of every command

    matplotlib.use("Agg")  # files only, no display; must precede pyplot
    import matplotlib.pyplot as plt

    return plt


def short_aspect(aspect: str) -> str:
    """'ARtag:0 ARtag:1 ARtag:4 | grasp' -> '0 1 4 +G': tag ids left to right, G for a grasp."""
    visual, _, tactile = aspect.partition("|")
    ids = [t.split(":", 1)[1] if ":" in t else t for t in visual.split()]
    text = " ".join(ids) if ids else "none"
    return text + (" +G" if tactile.strip() else "")


def heatmap_axes(q: Mapping[EdgeKey, float]) -> tuple[list[str], list[tuple[str, str]]]:
    """Rows (aspects s) and columns ((a, s')) of a value heatmap, both sorted."""
    rows = sorted({k[0] for k in q} | {k[2] for k in q})
    cols = sorted({(k[1], k[2]) for k in q}, key=lambda c: (c[0] != "ORBIT", c))
    return rows, cols


def heatmap_matrix(
    q: Mapping[EdgeKey, float], rows: Sequence[str], cols: Sequence[tuple[str, str]]
) -> np.ndarray:
    """f(s, a, s') laid out rows x cols; NaN where the edge is not (yet) in the graph."""
    r = {s: i for i, s in enumerate(rows)}
    c = {col: j for j, col in enumerate(cols)}
    out = np.full((len(rows), len(cols)), np.nan)
    for (s, a, s2), f in q.items():
        out[r[s], c[(a, s2)]] = f
    return out


def _band(ax, x: np.ndarray, ys: np.ndarray, colour: str, label: str, style: str = "-") -> None:
    """Mean line and a +/- one std band over the rows of `ys`, ignoring NaN (stopped runs)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a column with no run left is NaN
        mean, std = np.nanmean(ys, axis=0), np.nanstd(ys, axis=0)
    ax.plot(x, mean, style, color=colour, label=label, lw=1.6)
    ax.fill_between(x, mean - std, mean + std, color=colour, alpha=0.2, lw=0)


def fig_q_heatmaps(
    trace: RunTrace, checkpoints: Sequence[int], path: Path, policy: str = PROPOSED
) -> Path:
    plt = _pyplot()
    from matplotlib.colors import LogNorm

    final = trace.q_at(checkpoints[-1])
    rows, cols = heatmap_axes(final)  # edges only accumulate: the last panel has every edge
    ncols = min(5, len(checkpoints))
    nrows = math.ceil(len(checkpoints) / ncols)
    cell = 0.2  # inches per heatmap cell; room below for the rotated column labels
    width = 1.4 + ncols * (cell * len(cols) + 0.2) + 1.1
    height = 0.7 + nrows * (cell * len(rows) + 0.4) + 0.9
    fig, axes = plt.subplots(
        nrows,
        ncols,
        squeeze=False,
        sharex=True,
        sharey=True,
        figsize=(width, height),
        layout="constrained",
    )
    cmap = plt.get_cmap("turbo").with_extremes(bad="0.88", under=plt.get_cmap("turbo")(0.0))
    norm = LogNorm(*Q_RANGE, clip=True)
    image = None
    for ax, k in zip(axes.flat, checkpoints, strict=False):
        values = heatmap_matrix(trace.q_at(k), rows, cols)
        image = ax.imshow(
            np.ma.masked_invalid(values),
            cmap=cmap,
            norm=norm,
            aspect="auto",
            interpolation="nearest",
        )
        ax.set_title(f"{k} actions", fontsize=9)
    for ax in axes.flat[len(checkpoints) :]:
        ax.set_visible(False)
    single = len({a for a, _ in cols}) == 1
    col_labels = [short_aspect(s2) if single else f"{a[0]}:{short_aspect(s2)}" for a, s2 in cols]
    for ax in axes[:, 0]:
        ax.set_yticks(range(len(rows)), [short_aspect(s) for s in rows], fontsize=7)
        ax.set_ylabel("aspect s (tag ids)", fontsize=8)
    for ax in axes[-1, :]:
        ax.set_xticks(range(len(cols)), col_labels, fontsize=7, rotation=90)
        ax.set_xlabel(f"s' after {cols[0][0]}" if single else "(a, s')", fontsize=8)
    bar = fig.colorbar(image, ax=axes, shrink=0.9, pad=0.02)
    bar.set_label("f(s, a, s'), log scale\n(grey: edge not discovered)", fontsize=8)
    fig.suptitle(f"Q-values f(s, a, s') of {policy} run {trace.run_id}", fontsize=10)
    return _save(fig, path)


def fig_log_reward(traces: Sequence[RunTrace], steps: int, path: Path) -> Path:
    plt = _pyplot()
    x = np.arange(1, steps + 1)
    ys = np.array([np.log10(np.maximum(t.curve("reward", steps), REWARD_FLOOR)) for t in traces])
    fig, ax = plt.subplots(figsize=(7, 3.6), layout="constrained")
    _band(
        ax, x, ys, COLOURS[PROPOSED], f"{LABELS[PROPOSED]} (imsl), mean ± std, {len(traces)} trials"
    )
    ax.set_xlabel("actions executed")
    ax.set_ylabel("log10 immediate reward")
    ax.set_xlim(1, steps)
    ax.set_title("Immediate intrinsic reward after each ORBIT action", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    return _save(fig, path)


def fig_orbit_vs_grasp(
    orbit: Sequence[RunTrace],
    grasp: Sequence[RunTrace],
    steps: int,
    path: Path,
    truth: TruthLike | None = None,
) -> Path:
    plt = _pyplot()
    x = np.arange(1, steps + 1)
    fig, ax = plt.subplots(figsize=(7.5, 5.0), layout="constrained")
    right = ax.twinx()
    groups = (("{ORBIT}", orbit, COLOURS[PROPOSED]), ("{ORBIT, GRASP}", grasp, COLOURS["grasp"]))
    for name, traces, colour in groups:
        edges = np.array([t.curve("edges", steps) for t in traces])
        mean_q = np.array([t.curve("mean_q", steps) for t in traces])
        _band(ax, x, edges, colour, f"A = {name}: transitions ({len(traces)} trials)")
        _band(right, x, mean_q, colour, f"A = {name}: mean Q", style=":")
    if truth is not None:
        ax.axhline(
            len(truth.orbit),
            color=COLOURS[PROPOSED],
            ls="--",
            lw=0.8,
            alpha=0.7,
            label="ground truth: ORBIT edges",
        )
        every = getattr(truth, "edges", None)  # all true edges, if the truth knows GRASP
        if every is not None and "GRASP" in truth.actions:
            ax.axhline(
                every.num_rows,
                color=COLOURS["grasp"],
                ls="--",
                lw=0.8,
                alpha=0.7,
                label="ground truth: ORBIT + GRASP + RELEASE edges",
            )
    ax.set_xlabel("actions executed")
    ax.set_ylabel("transitions discovered (solid)")
    right.set_ylabel("mean Q over edges (dotted)")
    ax.set_xlim(1, steps)
    ax.set_ylim(bottom=0)
    right.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    handles = ax.get_legend_handles_labels()
    more = right.get_legend_handles_labels()
    # Below the axes: inside, it would hide the curves, which fill the whole plot.
    ax.legend(
        handles[0] + more[0],
        handles[1] + more[1],
        loc="upper center",
        fontsize=8,
        bbox_to_anchor=(0.5, -0.14),
        ncol=2,
        frameon=False,
    )
    ax.set_title("imsl with more actions and modalities: transitions and mean Q", fontsize=10)
    return _save(fig, path)


def fig_model_error(traces: Mapping[str, Sequence[RunTrace]], steps: int, path: Path) -> Path:
    plt = _pyplot()
    x = np.arange(1, steps + 1)
    fig, ax = plt.subplots(figsize=(7, 3.8), layout="constrained")
    for policy in (PROPOSED, BASELINE):
        runs = traces[policy]
        errors = np.array([t.curve("error", steps) for t in runs])
        _band(ax, x, errors, COLOURS[policy], f"{LABELS[policy]} ({policy}), {len(runs)} trials")
    ax.set_xlabel("actions executed |A|")
    ax.set_ylabel("model error (rad)")
    ax.set_xlim(1, steps)
    ax.set_ylim(0, math.pi)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Model error against ground truth, A = {ORBIT} (mean ± std)", fontsize=10)
    return _save(fig, path)


def fig_action_sets(panel_list: Sequence[Panel], path: Path) -> Path:
    """One panel per action set: true transitions found, imsl and random, the truth's totals."""
    plt = _pyplot()
    fig, axes = plt.subplots(
        1, len(panel_list), figsize=(5.0 * len(panel_list), 4.4), layout="constrained"
    )
    for ax, panel in zip(np.atleast_1d(axes), panel_list, strict=True):
        x = np.arange(1, panel.steps + 1)
        for policy in action_sets.POLICIES:
            runs = panel.traces[policy]
            try:
                found = np.array([t.curve("all_truth_found", panel.steps) for t in runs])
            except TraceError as exc:
                raise TableError(str(exc)) from exc
            label = f"{LABELS[policy]} ({policy}), {len(runs)} trials"
            _band(ax, x, found, COLOURS[policy], label)
        for (label, count), style in zip(panel.totals, TOTAL_STYLES, strict=False):
            ax.axhline(count, color="0.3", ls=style, lw=0.9, label=label)
        names = ", ".join(panel.actions)
        ax.set_title(f"A = {{{names}}}", fontsize=10)
        ax.set_xlabel("actions executed")
        ax.set_xlim(1, panel.steps)
        ax.set_ylim(0, 1.05 * max(count for _, count in panel.totals))
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    np.atleast_1d(axes)[0].set_ylabel("true transitions found (mean ± std)")
    fig.suptitle("Ground-truth transitions found against actions executed", fontsize=11)
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    _pyplot().close(fig)
    return path


def make_figures(
    traces: Mapping[tuple[str, tuple[str, ...]], Sequence[RunTrace]],
    steps: int,
    checkpoints: Sequence[int],
    out_dir: Path,
    truth: TruthLike | None = None,
    heatmap_trial: int = 0,
) -> list[Path]:
    """All four figures from traces keyed by (policy, action set); returns the paths written.

    The heatmap run needs value snapshots at `checkpoints`, the error figure needs traces made
    with truth.
    """
    need = [(PROPOSED, ORBIT), (BASELINE, ORBIT), (PROPOSED, ORBIT_GRASP)]
    for key in need:
        if not traces.get(key):
            raise TableError(f"figures need {key[0]} runs with actions {action_set_name(key[1])}")
    imsl = traces[(PROPOSED, ORBIT)]
    if not 0 <= heatmap_trial < len(imsl):
        raise TableError(f"--heatmap-trial {heatmap_trial}: there are {len(imsl)} imsl trials")
    out_dir = Path(out_dir)
    try:
        return [
            fig_q_heatmaps(imsl[heatmap_trial], checkpoints, out_dir / FILES["fig2"]),
            fig_log_reward(imsl, steps, out_dir / FILES["fig3"]),
            fig_orbit_vs_grasp(
                imsl, traces[(PROPOSED, ORBIT_GRASP)], steps, out_dir / FILES["fig4"], truth
            ),
            fig_model_error(
                {PROPOSED: imsl, BASELINE: traces[(BASELINE, ORBIT)]},
                steps,
                out_dir / FILES["fig5"],
            ),
        ]
    except TraceError as exc:
        raise TableError(str(exc)) from exc


# ------------------------------------------------------------------------ the CLI
def add_command(subparsers: argparse._SubParsersAction) -> None:
    """Register `figures` with the `python -m analyze` parser."""
    parser = subparsers.add_parser(
        "figures",
        help="Figs. 2-4 and the model-error curve as PNG (runs or reuses trials)",
        description=__doc__.split("\n\n")[0],
    )
    cli_options.add_trial_options(parser)
    cli_options.add_evaluation_options(parser)
    parser.add_argument(
        "--heatmap-trial",
        type=non_negative_int,
        default=0,
        help="which imsl ORBIT trial Fig. 2 shows",
    )
    parser.add_argument(
        "--lift-truth",
        type=Path,
        default=action_sets.DEFAULT_LIFT_TRUTH,
        help=f"the ORBIT+GRASP+LIFT+PLACE ground truth of {action_sets.FILE}",
    )
    cli_options.add_run_dirs_option(
        parser,
        "use these runs instead of planning trials (implies --reuse-only); "
        "needs imsl and random ORBIT runs and imsl ORBIT+GRASP runs, and for "
        f"{action_sets.FILE} random ORBIT+GRASP and both policies' ORBIT+GRASP+LIFT+PLACE runs",
    )
    parser.set_defaults(run=_run_command)


def _run_command(args: argparse.Namespace) -> int:
    # Bad input raises an AtgError (TableError, TrialError, TraceError): one line and exit 2.
    truth = read_truth_checked(args.truth, ORBIT)  # before any (long) collection
    if args.run_dirs:
        infos = explicit_runs(args.run_dirs)
        budgets = [i.steps for i in infos if i.actions in (ORBIT, ORBIT_GRASP)]
        steps = args.steps or min(budgets, default=DEFAULT_STEPS)  # lift runs: their own panel
    else:
        steps = args.steps or DEFAULT_STEPS
        runs = cli_options.trial_runs_from_args(args, (PROPOSED, BASELINE), ORBIT, steps)
        runs += cli_options.trial_runs_from_args(args, (PROPOSED,), ORBIT_GRASP, steps)
        infos = [read_run_info(r.run_dir) for r in runs]
    reason = action_sets.why_not(infos, truth, args.lift_truth)
    lift = action_sets.read_lift_truth(args.lift_truth) if reason is None else None
    checkpoints = checkpoints_for(steps, args.every)
    traces: dict[tuple[str, tuple[str, ...]], list[RunTrace]] = {}
    for actions in (ORBIT, ORBIT_GRASP):
        group = [i for i in infos if i.actions == actions]
        # Model error is an ORBIT-table quantity; the ORBIT+GRASP runs are traced without it (the
        # truth gives them only the true transitions found, for fig4_action_sets.png).
        by_policy = trace_by_policy(group, truth, checkpoints, orbit_error=actions == ORBIT)
        for policy, found in by_policy.items():
            traces[(policy, actions)] = found
    written = make_figures(traces, steps, checkpoints, args.out, truth, args.heatmap_trial)
    if lift is None:
        print(f"skipped {action_sets.FILE}: {reason}")
    else:
        panels = action_sets.panels(infos, traces, truth, lift)
        written.append(fig_action_sets(panels, args.out / action_sets.FILE))
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
