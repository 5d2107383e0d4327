"""The report's curves (PNG): model error and transitions found against actions, and the action
mix per window of actions. matplotlib's object API: no pyplot, no global backend."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from analyze.report.graph import ACTION_COLOURS, OTHER_COLOUR
from analyze.scores.run_score import RunScore

DPI = 110


def _save(fig: Figure, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    return path


def score_curves(score: RunScore, path: Path) -> Path:
    """Model error (left) and true transitions found (right) after every action, checkpoints
    marked."""
    trace = score.trace
    if trace is None or trace.error is None or trace.all_truth_found is None:
        raise ValueError("score_curves needs a score traced with truth")
    x = np.arange(1, trace.n + 1)
    marks = [c.actions for c in score.checkpoints]
    fig = Figure(figsize=(10, 3.6), layout="constrained")
    left, right = fig.subplots(1, 2)
    left.plot(x, trace.error, color="tab:blue", lw=1.4)
    left.plot(marks, [c.model_error for c in score.checkpoints], "o", color="tab:blue", ms=4)
    left.set_ylim(0, math.pi)
    left.set_ylabel("model error (rad)")
    left.set_title(f"Model error over {score.truth_orbit_edges} true ORBIT edges", fontsize=10)
    right.plot(x, trace.all_truth_found, color="tab:green", lw=1.4, label="every action type")
    if "GRASP" in score.actions:
        right.plot(x, trace.truth_found, color="tab:blue", lw=1.0, ls="--", label="ORBIT edges")
    right.plot(marks, [c.found for c in score.checkpoints], "o", color="tab:green", ms=4)
    right.axhline(score.truth_edges, color="0.4", ls=":", lw=1, label="ground truth")
    right.set_ylim(0, score.truth_edges * 1.08)
    right.set_ylabel("true transitions found")
    right.set_title(f"Transitions found, of {score.truth_edges}", fontsize=10)
    right.legend(fontsize=8, loc="center right")
    for ax in (left, right):
        ax.set_xlabel("actions executed")
        ax.set_xlim(1, max(trace.n, 2))
        ax.grid(alpha=0.3)
    return _save(fig, path)


def action_mix(actions: Sequence[str], window: int, path: Path) -> Path:
    """Stacked bars: how many of each action type in every `window` actions."""
    kinds = list(dict.fromkeys(actions))
    starts = list(range(0, len(actions), window))
    fig = Figure(figsize=(10, 3.0), layout="constrained")
    ax = fig.subplots()
    bottom = np.zeros(len(starts))
    for kind in kinds:
        counts = np.array([actions[s : s + window].count(kind) for s in starts], dtype=float)
        colour = ACTION_COLOURS.get(kind, OTHER_COLOUR)
        ax.bar(
            starts,
            counts,
            width=window * 0.9,
            bottom=bottom,
            align="edge",
            color=colour,
            label=f"{kind} ({actions.count(kind)})",
        )
        bottom += counts
    ax.set_xlabel("actions executed")
    ax.set_ylabel(f"actions per {window}")
    ax.set_xlim(0, max(len(actions), 1))
    ax.set_title("Action mix", fontsize=10)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.grid(alpha=0.3, axis="y")
    return _save(fig, path)
