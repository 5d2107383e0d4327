"""Table I's outputs: Markdown, CSV, the headline metrics (JSON) and the forward-model figure."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from analyze.paper.stats import BASELINE, LABELS, PROPOSED, PolicyErrors, TableI
from analyze.trials.plan import action_set_name
from atglab.parts import write_bytes_atomic
from atglab.seeding import Stream, make_rng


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
        "action_set": action_set_name(table.action_set),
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
    import matplotlib  # lazily: it adds 0.3 s to the start of every command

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
        series, kind = name.rsplit("_", 1)
        what = "held-out log-likelihood (nats)" if kind == "ll" else "KL(truth || model) (nats)"
        action, _, density = series.partition("_")
        model = "posterior predictive" if density == "student" else "plug-in Gaussian"
        ax.set_title(f"{action.upper()}, {model}:\n{what}", fontsize=9)
        ax.set_xlabel("actions")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
