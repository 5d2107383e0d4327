"""Planning against the learning budget: the central figure and table of docs/planning.md.

`python -m analyze plan-budget PLAN_DIR... --out DIR` reads planning folders (`python -m use
plan`, one library x goal x episode seed each) and groups their episodes by the library's policy
(imsl, random, or truth: `python -m analyze truth-model`), its learning budget (the actions each
of its pooled runs gave, `learn library --budget`) and the episodes' root seed (`use plan
--seed`); folders of random actions (`use plan --planner random`) are one more cell, `actions`,
whatever their library. Every library of one root seed meets the same episodes, so an episode
(root seed, goal, episode) is one unit with an outcome under every library: the intervals of
differences and ratios come from resampling those units (a paired bootstrap). A goal that no
aspect of a library's model satisfies has no folder (`use plan` refuses it: the model does not
know the goal exists); its episodes count as failures of that library, each spending the
episode budget, and any other missing episode is an error.

Writes, under DIR:
- plan_budget.csv: per policy x budget x root seed (and `all`, pooled): episodes, success rate
  with its Wilson 95 % interval, mean actions (a failure counts the episode budget) with its
  normal 95 % interval, and mean actions over the successes;
- plan_budget_goals.csv: the same per goal (no intervals);
- plan_budget.json: the targets of docs/planning.md: the largest imsl budget's success and its
  mean actions over the oracle's on the same episodes, and the learning budget each policy
  needs to reach 95 % success (linear between the measured budgets) with their ratio, and the
  goals counted as failed because a library's model lacks them (`unplannable`);
- plan_budget.png: success and mean actions against the budget, imsl and random, the oracle as
  a line.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from atglab.errors import AtgError
from atglab.objects import get_object
from atglab.parts import TableError, read_table, write_bytes_atomic
from atglab.seeding import Stream, make_rng
from learn.library import load_library
from use.goals import parse_goal
from use.plan import EPISODES, mean_interval, wilson

TARGET = 0.95  # the success the learning budgets are compared at
BOOTSTRAP = 2000
COLOURS = {"imsl": "tab:blue", "random": "tab:orange", "truth": "black"}
ORDER = {"imsl": 0, "random": 1, "truth": 2, "actions": 3}  # the table's: learned, oracle, none

Cell = tuple[str, int]  # (policy, budget)
Unit = tuple[int, str, int]  # (root seed, goal, episode)


class PlanBudgetError(AtgError, ValueError):
    """A folder is no planning folder, or the folders do not make a paired design."""


@dataclass(frozen=True)
class Grid:
    """Success (bool) and actions per unit and cell; every cell has every unit."""

    units: list[Unit]
    cells: list[Cell]
    success: np.ndarray  # (units, cells)
    actions: np.ndarray  # (units, cells)
    budget: int  # actions per episode
    unplannable: list[tuple[Cell, int, str]]  # (cell, root seed, goal): its model lacks the goal


def expresses(models: Path, obj: str, goal: str) -> bool:
    """Some aspect of `obj`'s model in the library `models` satisfies `goal` (use plan plans it)."""
    model = load_library(models, [obj])[obj]
    parsed = parse_goal(goal, get_object(obj))
    return any(parsed.holds(aspect) for aspect, _ in model.aspects)


def fail_unplannable(
    outcome: dict[Cell, dict[Unit, tuple[bool, int]]],
    libraries: dict[tuple[int, Cell], tuple[Path, str]],
    budget: int,
) -> list[tuple[Cell, int, str]]:
    """Every episode of a goal a library's model lacks, as a failure spending the budget."""
    units = set().union(*(o.keys() for o in outcome.values()))
    lacking = []
    for cell, got in outcome.items():
        for root, goal in sorted({(u[0], u[1]) for u in units if u not in got}):
            library = libraries.get((root, cell))
            if library is not None and not expresses(*library, goal):
                lacking.append((cell, root, goal))
                got.update({u: (False, budget) for u in units if u[:2] == (root, goal)})
    return sorted(lacking)


def read_grid(folders: list[Path]) -> Grid:
    """The episodes of every folder, keyed by unit and cell (module docstring)."""
    outcome: dict[Cell, dict[Unit, tuple[bool, int]]] = defaultdict(dict)
    libraries: dict[tuple[int, Cell], tuple[Path, str]] = {}  # (root seed, cell) -> its library
    budgets = set()
    for folder in folders:
        try:
            summary = json.loads((Path(folder) / "summary.json").read_text())
            rows = read_table(folder, "episodes", schema=EPISODES).to_pylist()
        except (OSError, ValueError, TableError) as exc:
            raise PlanBudgetError(f"{folder}: not a planning folder ({exc})") from exc
        model = load_library(Path(summary["models"]), [summary["object"]])[summary["object"]]
        per_run = {p.budget for p in model.runs}
        if len(per_run) != 1 or len({p.policy for p in model.runs}) != 1:
            raise PlanBudgetError(f"{summary['models']}: runs of different policies or budgets")
        # Random actions (`use plan --planner random`) are one baseline whatever the library.
        cell = (
            ("actions", 0)
            if summary.get("planner") == "random"
            else (model.runs[0].policy, per_run.pop())
        )
        budgets.add(int(summary["budget"]))
        libraries[(int(summary["seed"]), cell)] = (Path(summary["models"]), summary["object"])
        for r in rows:
            unit = (int(summary["seed"]), str(summary["goal"]), int(r["episode"]))
            if unit in outcome[cell]:
                raise PlanBudgetError(f"{folder}: episode {unit} of {cell} given twice")
            outcome[cell][unit] = (bool(r["success"]), int(r["actions"]))
    if len(budgets) != 1:
        raise PlanBudgetError(f"the folders' episode budgets differ: {sorted(budgets)}")
    budget = budgets.pop()
    unplannable = fail_unplannable(outcome, libraries, budget)
    cells = sorted(outcome, key=lambda c: (ORDER.get(c[0], len(ORDER)), c))
    units = sorted(set().union(*(outcome[c].keys() for c in cells)))
    missing = [(c, u) for c in cells for u in units if u not in outcome[c]]
    if missing:
        (policy, n), unit = missing[0]
        raise PlanBudgetError(
            f"{len(missing)} episodes missing, e.g. {unit} for {policy} at {n} actions: every "
            "library must meet the same goals and episode seeds"
        )
    success = np.array([[outcome[c][u][0] for c in cells] for u in units])
    actions = np.array([[outcome[c][u][1] for c in cells] for u in units])
    return Grid(units, cells, success, actions, budget, unplannable)


def _row(policy: str, budget: int, root: str, goal: str, ok: np.ndarray, acts: np.ndarray) -> dict:
    n, k = len(ok), int(ok.sum())
    won = acts[ok].tolist()
    return {
        "policy": policy,
        "learning_budget": budget,
        "root_seed": root,
        "goal": goal,
        "episodes": n,
        "successes": k,
        "success_rate": k / n,
        "success_ci": wilson(k, n),
        "mean_actions": float(acts.mean()),
        "mean_actions_ci": mean_interval(acts.tolist()),
        "mean_actions_success": float(np.mean(won)) if won else None,
    }


def table_rows(grid: Grid, by_goal: bool) -> list[dict]:
    """One row per cell and root seed (pooled: `all`), or per cell, root seed and goal."""
    roots = sorted({u[0] for u in grid.units})
    goals = sorted({u[1] for u in grid.units}) if by_goal else ["all"]
    keys = [(str(r), g) for r in roots for g in goals] + ([] if by_goal else [("all", "all")])
    out = []
    for j, (policy, budget) in enumerate(grid.cells):
        for root, goal in keys:
            mask = np.array(
                [(root in ("all", str(u[0]))) and goal in ("all", u[1]) for u in grid.units]
            )
            ok, acts = grid.success[mask, j], grid.actions[mask, j]
            out.append(_row(policy, budget, root, goal, ok, acts))
    return out


def crossing(budgets: list[int], rates: np.ndarray, target: float = TARGET) -> float | None:
    """The learning budget at which the success curve first reaches `target`, linear between
    the measured budgets (the first budget if it is there already; None: never)."""
    for i, (b, r) in enumerate(zip(budgets, rates, strict=True)):
        if r >= target:
            if i == 0:
                return float(b)
            b0, r0 = budgets[i - 1], rates[i - 1]
            return float(b0 + (target - r0) / (r - r0) * (b - b0))
    return None


def _stat(grid: Grid, idx: np.ndarray) -> dict:
    """The targets' statistics on the units `idx` (all of them, or a bootstrap resample)."""
    s, a = grid.success[idx].mean(axis=0), grid.actions[idx].mean(axis=0)
    out: dict = {}
    for policy in ("imsl", "random"):
        js = [j for j, c in enumerate(grid.cells) if c[0] == policy]
        out[f"{policy}_to_target"] = crossing([grid.cells[j][1] for j in js], s[js])
    truth = [j for j, c in enumerate(grid.cells) if c[0] == "truth"]
    imsl = [j for j, c in enumerate(grid.cells) if c[0] == "imsl"]
    if truth and imsl:
        out["actions_ratio"] = float(a[imsl[-1]] / a[truth[0]])
    return out


def targets(grid: Grid, seed: int = 0) -> dict:
    """The targets of docs/planning.md with paired-bootstrap 95 % intervals over the units."""
    every = np.arange(len(grid.units))
    point = _stat(grid, every)
    rng = make_rng(seed, Stream.BOOTSTRAP)
    draws = [_stat(grid, rng.integers(len(every), size=len(every))) for _ in range(BOOTSTRAP)]
    out: dict = {"units": len(every), "bootstrap": {"resamples": BOOTSTRAP, "seed": seed}}
    for key, value in point.items():
        got = [d[key] for d in draws]
        never = sum(v is None for v in got)
        # A resample in which the curve never reaches the target stands at +inf.
        arr = np.array([math.inf if v is None else v for v in got])
        low, high = np.percentile(arr, [2.5, 97.5], method="nearest")
        out[key] = {
            "value": value,
            "ci95": [None if math.isinf(v) else float(v) for v in (low, high)],
            "resamples_never": never,
        }
    imsl = [j for j, c in enumerate(grid.cells) if c[0] == "imsl"]
    if imsl:
        j = imsl[-1]
        k, n = int(grid.success[:, j].sum()), len(every)
        out["imsl_at_largest_budget"] = {
            "learning_budget": grid.cells[j][1],
            "success_rate": k / n,
            "success_ci95": list(wilson(k, n)),
        }
    out["imsl_over_random_to_target"] = _ratio(point, draws, max(c[1] for c in grid.cells))
    out["unplannable"] = [
        {"policy": c[0], "learning_budget": c[1], "root_seed": root, "goal": goal}
        for c, root, goal in grid.unplannable
    ]
    return out


def _ratio(point: dict, draws: list[dict], largest: int) -> dict:
    """imsl's learning budget to the target over random's. Where random never reaches it, its
    need is taken as the largest budget measured: the ratio is then an upper bound (`bound`)."""

    def ratio(d: dict) -> float:
        x, y = d.get("imsl_to_target"), d.get("random_to_target")
        if x is None:
            return math.inf
        return x / (largest if y is None else y)

    got = np.array([ratio(d) for d in draws])
    low, high = np.percentile(got, [2.5, 97.5], method="nearest")
    value = ratio(point)
    return {
        "value": None if math.isinf(value) else value,
        "bound": point.get("random_to_target") is None,
        "ci95": [None if math.isinf(v) else float(v) for v in (low, high)],
    }


def _fmt(v: object) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.4f}"
    if isinstance(v, list | tuple):
        return " ".join(_fmt(x) for x in v)
    return str(v)


def to_csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: _fmt(v) for k, v in r.items()})
    return buf.getvalue()


def figure(rows: list[dict], budget: int, path: Path) -> Path:
    """Success and mean actions against the learning budget, pooled over the root seeds (with
    their 95 % intervals), each root seed a thin line; the oracle a horizontal line."""
    import matplotlib  # lazily: it adds 0.3 s to the start of every command

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.6), layout="constrained")
    panels = (("success_rate", "success_ci"), ("mean_actions", "mean_actions_ci"))
    for ax, (key, ci) in zip(axes, panels, strict=True):
        for policy in ("imsl", "random"):
            mine = [r for r in rows if r["policy"] == policy]
            for root in sorted({r["root_seed"] for r in mine}):
                rs = [r for r in mine if r["root_seed"] == root]
                x = [r["learning_budget"] for r in rs]
                y = [r[key] for r in rs]
                if root != "all":
                    ax.plot(x, y, color=COLOURS[policy], lw=0.8, alpha=0.5, ls=":")
                    continue
                lo = [r[ci][0] if r[ci] else r[key] for r in rs]
                hi = [r[ci][1] if r[ci] else r[key] for r in rs]
                ax.plot(x, y, "o-", color=COLOURS[policy], label=f"{policy}-learned")
                ax.fill_between(x, lo, hi, color=COLOURS[policy], alpha=0.15)
        for r in rows:
            if r["policy"] == "truth" and r["root_seed"] == "all":
                ax.axhline(r[key], color="black", ls="--", lw=1, label="ground truth (oracle)")
        budgets = sorted({r["learning_budget"] for r in rows if r["policy"] in ("imsl", "random")})
        ax.set_xscale("log")  # the budgets roughly double from one to the next
        ax.set_xticks(budgets, [str(b) for b in budgets])
        ax.minorticks_off()
        ax.set_xlabel("learning actions per run (3 runs pooled)")
        ax.grid(alpha=0.3)
    axes[0].axhline(TARGET, color="grey", lw=0.6)
    axes[0].set_ylabel("success within the episode budget")
    axes[1].set_ylabel(f"mean actions (a failure counts {budget})")
    axes[0].legend(fontsize=8, loc="lower right")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def add_command(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "plan-budget",
        help="planning success and actions against the learning budget (use plan folders)",
        description=__doc__.split("\n")[0],
    )
    parser.add_argument(
        "plan_dirs",
        type=Path,
        nargs="+",
        metavar="PLAN_DIR",
        help="planning folders (python -m use plan), one per library x goal x episode seed",
    )
    parser.add_argument("--out", type=Path, required=True, help="folder for the CSV, JSON, PNG")
    parser.set_defaults(run=_run)


def _run(args: argparse.Namespace) -> int:
    grid = read_grid(args.plan_dirs)
    rows = table_rows(grid, by_goal=False)
    files = {
        "plan_budget.csv": to_csv(rows),
        "plan_budget_goals.csv": to_csv(table_rows(grid, by_goal=True)),
        "plan_budget.json": json.dumps(targets(grid), indent=2) + "\n",
    }
    for name, text in files.items():
        write_bytes_atomic(args.out / name, text.encode())
    figure(rows, grid.budget, args.out / "plan_budget.png")
    print(files["plan_budget.json"], end="")
    return 0
