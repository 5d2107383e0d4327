"""`python -m analyze plan-budget`: planning folders of libraries at two learning budgets, read
back as a paired grid (the same episodes under every library), its table, targets and figure."""

from __future__ import annotations

import csv
import json

import pytest

from analyze.__main__ import main as analyze_main
from analyze.paper.plan_budget import crossing
from learn.__main__ import main as learn_main
from learn.library import load_library
from use.__main__ import main as use_main


def test_the_budget_to_the_target_is_linear_between_the_measured_budgets() -> None:
    assert crossing([100, 200, 300], [0.5, 0.9, 1.0]) == pytest.approx(250.0)
    assert crossing([100, 200], [0.96, 1.0]) == 100.0
    assert crossing([100, 200], [0.5, 0.9]) is None


@pytest.fixture(scope="module")
def plan_folders(tiny_collect, tmp_path_factory):
    """The tiny collect pooled at 2 and 6 actions, each planning tag=3 on the same 2 episodes;
    a third folder at 6 actions with 1 episode (not paired with the others)."""
    root = tmp_path_factory.mktemp("budget")
    folders = {}
    for budget, episodes in ((2, 2), (6, 2), (6, 1)):
        models = root / f"models-{budget}"
        if not models.exists():
            args = ["library", str(tiny_collect.reference), "--out", str(models)]
            assert learn_main([*args, "--budget", str(budget)]) == 0
        out = root / f"plan-{budget}-{episodes}"
        args = ["plan", "--models", str(models), "--goal", "tag=3", "--episodes", str(episodes)]
        args += ["--budget", "3", "--out", str(out), "--db", str(root / "atg.duckdb"), "--quiet"]
        assert use_main(args) == 0
        folders[(budget, episodes)] = out
    return folders


def test_plan_budget_writes_the_table_targets_and_figure(plan_folders, tmp_path) -> None:
    dirs = [str(plan_folders[(2, 2)]), str(plan_folders[(6, 2)])]
    assert analyze_main(["plan-budget", *dirs, "--out", str(tmp_path)]) == 0
    rows = list(csv.DictReader((tmp_path / "plan_budget.csv").open()))
    assert [(r["policy"], r["learning_budget"], r["root_seed"]) for r in rows] == [
        ("imsl", "2", "0"),
        ("imsl", "2", "all"),
        ("imsl", "6", "0"),
        ("imsl", "6", "all"),
    ]
    assert all(r["episodes"] == "2" for r in rows)
    goals = list(csv.DictReader((tmp_path / "plan_budget_goals.csv").open()))
    assert {r["goal"] for r in goals} == {"tag=3"}
    targets = json.loads((tmp_path / "plan_budget.json").read_text())
    assert targets["units"] == 2 and targets["imsl_at_largest_budget"]["learning_budget"] == 6
    assert (tmp_path / "plan_budget.png").stat().st_size > 0


def test_unpaired_folders_are_one_line_and_exit_2(plan_folders, tmp_path, capsys) -> None:
    dirs = [str(plan_folders[(2, 2)]), str(plan_folders[(6, 1)])]
    assert analyze_main(["plan-budget", *dirs, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("analyze plan-budget: error: 1 episodes missing") and "\n" not in err
    assert analyze_main(["plan-budget", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "not a planning folder" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_a_goal_the_smaller_library_lacks_counts_as_failed_there(plan_folders, tmp_path) -> None:
    """`use plan` refuses a goal no aspect of the model satisfies; in the grid that library fails
    every episode of the goal, each spending the episode budget."""
    small, large = (plan_folders[(n, 2)].parent / f"models-{n}" for n in (2, 6))
    aspects = {
        n: {a for a, _ in load_library(m)["ARcube"].aspects} for n, m in ((2, small), (6, large))
    }
    goal = f"aspect={sorted(aspects[6] - aspects[2])[0]}"
    args = ["--goal", goal, "--episodes", "2", "--budget", "3", "--quiet"]
    args += ["--db", str(tmp_path / "atg.duckdb")]
    assert use_main(["plan", "--models", str(small), *args, "--out", str(tmp_path / "s")]) == 2
    assert use_main(["plan", "--models", str(large), *args, "--out", str(tmp_path / "l")]) == 0
    dirs = [str(plan_folders[(2, 2)]), str(plan_folders[(6, 2)]), str(tmp_path / "l")]
    assert analyze_main(["plan-budget", *dirs, "--out", str(tmp_path / "o")]) == 0
    goals = list(csv.DictReader((tmp_path / "o" / "plan_budget_goals.csv").open()))
    lacking = [r for r in goals if r["goal"] == goal and r["learning_budget"] == "2"]
    assert [(r["episodes"], r["successes"], r["mean_actions"]) for r in lacking] == [
        ("2", "0", "3.0000")
    ]
    targets = json.loads((tmp_path / "o" / "plan_budget.json").read_text())
    assert targets["unplannable"] == [
        {"policy": "imsl", "learning_budget": 2, "root_seed": 0, "goal": goal}
    ]


def test_random_actions_are_one_more_cell_whatever_the_library(plan_folders, tmp_path) -> None:
    large = plan_folders[(6, 2)].parent / "models-6"
    args = ["plan", "--models", str(large), "--goal", "tag=3", "--episodes", "2", "--budget"]
    args += ["3", "--planner", "random", "--db", str(tmp_path / "atg.duckdb"), "--quiet"]
    assert use_main([*args, "--out", str(tmp_path / "r")]) == 0
    dirs = [str(plan_folders[(2, 2)]), str(plan_folders[(6, 2)]), str(tmp_path / "r")]
    assert analyze_main(["plan-budget", *dirs, "--out", str(tmp_path / "o")]) == 0
    rows = list(csv.DictReader((tmp_path / "o" / "plan_budget.csv").open()))
    assert [(r["policy"], r["learning_budget"]) for r in rows if r["root_seed"] == "all"] == [
        ("imsl", "2"),
        ("imsl", "6"),
        ("actions", "0"),
    ]
