"""A sweep's summary: model error vs actions per variant, mean and 95% interval (Markdown, PNG).

A variant is one value of every axis but the seeds and trials (object, policy, rule, reward,
action set, budget); its replicates are its runs over root seeds and trials. The interval is the
95% t-interval of the mean, mean +/- t(0.975, n - 1) * std / sqrt(n) with the sample std
(ddof = 1); with one replicate there is none (n/a).
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pyarrow as pa
from scipy import stats

from atglab.parts import write_bytes_atomic

if TYPE_CHECKING:
    from analyze.sweeps.spec import Sweep

VARIANT = ("object", "policy", "rule", "reward", "action_set", "budget")
FIGURE = "error_vs_actions.png"


@dataclass(frozen=True, eq=False)
class Curve:
    """One variant's error at each checkpoint over its replicates."""

    variant: tuple
    actions: np.ndarray  # checkpoints
    n: int  # replicates
    mean: np.ndarray
    half_width: np.ndarray  # of the 95% interval; NaN with one replicate


def curves(table: pa.Table) -> list[Curve]:
    """One Curve per variant, in the order the variants first appear in `table`."""
    rows = table.select([*VARIANT, "actions", "error", "root_seed", "trial"]).to_pylist()
    grouped: dict[tuple, dict[int, list[float]]] = {}
    for row in rows:
        by_checkpoint = grouped.setdefault(tuple(row[k] for k in VARIANT), {})
        by_checkpoint.setdefault(row["actions"], []).append(row["error"])
    out = []
    for variant, by_checkpoint in grouped.items():
        actions = np.array(sorted(by_checkpoint))
        samples = [np.array(by_checkpoint[k], dtype=float) for k in actions]
        out.append(
            Curve(
                variant,
                actions,
                min(len(s) for s in samples),
                np.array([s.mean() for s in samples]),
                np.array([_half_width(s) for s in samples]),
            )
        )
    return out


def _half_width(x: np.ndarray) -> float:
    if len(x) < 2:
        return math.nan
    return float(stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))


def label(curve: Curve, varying: Sequence[int]) -> str:
    """The variant by the axes that differ between variants (all of them if none does)."""
    shown = varying or range(len(VARIANT))
    return " ".join(
        f"{VARIANT[i]}={curve.variant[i]}" if VARIANT[i] == "budget" else str(curve.variant[i])
        for i in shown
    )


def varying_axes(found: Sequence[Curve]) -> list[int]:
    return [i for i in range(len(VARIANT)) if len({c.variant[i] for c in found}) > 1]


def to_markdown(name: str, table: pa.Table, found: Sequence[Curve]) -> str:
    checkpoints = sorted({int(k) for c in found for k in c.actions})
    runs = len(set(table.column("run_id").to_pylist()))
    head = (
        f"# Sweep {name}\n\n{runs} runs, {len(found)} variants. Model error (rad) of the ORBIT "
        f"edge means after |A| actions: mean ± half-width of the 95% t-interval over each "
        f"variant's runs (n: root seeds x trials).\n"
    )
    columns = [*VARIANT, "n", *(str(k) for k in checkpoints)]
    lines = [
        head,
        "| " + " | ".join(columns) + " |",
        "| "
        + " | ".join("---" if i < len(VARIANT) else "---:" for i in range(len(columns)))
        + " |",
    ]
    for c in found:
        cells = [str(v) for v in c.variant] + [str(c.n)]
        at = {int(k): j for j, k in enumerate(c.actions)}
        for k in checkpoints:
            if k not in at:
                cells.append("")
                continue
            j = at[k]
            hw = "n/a" if math.isnan(c.half_width[j]) else f"{c.half_width[j]:.3f}"
            cells.append(f"{c.mean[j]:.3f} ± {hw}")
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", f"![error vs actions]({FIGURE})", ""]
    return "\n".join(lines)


def plot(name: str, found: Sequence[Curve], path: Path) -> None:
    import matplotlib  # lazily: it adds 0.3 s to the start of every command

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    varying = varying_axes(found)
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    for c in found:
        (line,) = ax.plot(
            c.actions, c.mean, marker="o", ms=3, label=f"{label(c, varying)} (n={c.n})"
        )
        band = np.nan_to_num(c.half_width)
        ax.fill_between(c.actions, c.mean - band, c.mean + band, color=line.get_color(), alpha=0.2)
    ax.set_xlabel("actions |A|")
    ax.set_ylabel("model error (rad)")
    ax.set_ylim(bottom=0)
    ax.set_title(f"sweep {name}: mean and 95% interval")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    plt.close(fig)
    write_bytes_atomic(path, buf.getvalue())


def write_report(sweep: Sweep, table: pa.Table) -> list[Path]:
    found = curves(table)
    summary = sweep.out / "summary.md"
    write_bytes_atomic(summary, to_markdown(sweep.name, table, found).encode())
    plot(sweep.name, found, sweep.out / FIGURE)
    return [summary, sweep.out / FIGURE]
