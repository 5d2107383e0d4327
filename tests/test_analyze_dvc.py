"""The dvc pipeline: params.yaml agrees with the seeding, dvc.yaml with params, dvc lists it all."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from analyze.trials.runner import run_name, seeds_yaml
from atglab.seeding import spawn_seeds

REPO = Path(__file__).resolve().parents[1]
PARAMS = yaml.safe_load((REPO / "params.yaml").read_text())
PIPELINE = yaml.safe_load((REPO / "dvc.yaml").read_text())
ACTIONS = {"orbit": ("ORBIT",), "orbit-grasp": ("ORBIT", "GRASP")}


def test_params_seeds_are_the_root_seeds_children() -> None:
    trials = PARAMS["trials"]
    assert len(trials) == PARAMS["n_trials"]
    assert [t["t"] for t in trials] == list(range(len(trials)))
    assert [t["seed"] for t in trials] == spawn_seeds(PARAMS["root_seed"], len(trials)), (
        "regenerate with: python -m analyze seeds "
        f"--root-seed {PARAMS['root_seed']} --trials {PARAMS['n_trials']}"
    )
    generated = yaml.safe_load(seeds_yaml(PARAMS["root_seed"], PARAMS["n_trials"]))
    assert generated == {"root_seed": PARAMS["root_seed"], "trials": trials}


def run_dirs(policies, action_names) -> set[str]:
    return {
        f"data/runs/{run_name('dvc', p, ACTIONS[a], t['t'])}"
        for p in policies
        for a in action_names
        for t in PARAMS["trials"]
    }


def test_table_and_figures_depend_on_every_run_they_read() -> None:
    names = [a["name"] for a in PARAMS["action_sets"]]
    assert set(names) == set(ACTIONS)
    stages = PIPELINE["stages"]
    table_runs = {d for d in stages["table"]["deps"] if d.startswith("data/runs/")}
    assert table_runs == run_dirs(PARAMS["policies"], ["orbit"])
    figure_runs = {d for d in stages["figures"]["deps"] if d.startswith("data/runs/")}
    assert figure_runs == run_dirs(PARAMS["policies"], ["orbit"]) | run_dirs(
        ["imsl"], ["orbit-grasp"]
    )


def _dvc(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    # The stages call `python`: make it this interpreter, as in an activated venv.
    path = f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"
    env = dict(os.environ, DVC_NO_ANALYTICS="1", PATH=path)
    return subprocess.run(
        [sys.executable, "-m", "dvc", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=3600,
    )


# What a clone needs for `dvc repro`: the pipeline, dvc's own files and the code the stages run.
CHECKOUT_FILES = ("dvc.yaml", "params.yaml", ".dvcignore", ".gitignore", "pyproject.toml")
CHECKOUT_DIRS = ("analyze", "atglab", "collect", "learn", "transform")


def _git(args: list[str], cwd: Path) -> str:
    result = subprocess.run(
        ["git", "-c", "user.name=test", "-c", "user.email=test@example.com", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        check=True,
    )
    return result.stdout


def git_clone(tmp_path: Path, params: dict | None = None) -> Path:
    """A fresh `git clone` of a repository holding this tree's pipeline and code.

    The clone is what a user gets: dvc.yaml, params.yaml (or `params` in its place), .dvc/config
    and the .gitignore files as committed, nothing built, no dvc.lock.
    """
    source = tmp_path / "source"
    source.mkdir()
    for name in CHECKOUT_FILES:
        shutil.copy(REPO / name, source / name)
    (source / ".dvc").mkdir()
    for name in ("config", ".gitignore"):
        shutil.copy(REPO / ".dvc" / name, source / ".dvc" / name)
    for name in CHECKOUT_DIRS:
        shutil.copytree(REPO / name, source / name, ignore=shutil.ignore_patterns("__pycache__"))
    (source / "data").mkdir()
    (source / "data" / ".gitkeep").touch()
    if params is not None:
        (source / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    _git(["init", "-q"], source)
    _git(["add", "-A"], source)
    _git(["commit", "-q", "-m", "pipeline"], source)
    _git(["clone", "-q", str(source), "clone"], tmp_path)
    return tmp_path / "clone"


def expected_stages(params: dict) -> set[str]:
    expected = {"ground_truth", "table", "figures"}
    for kind in ("collect", "transform", "learn"):
        expected |= {
            f"{kind}@{p}-actions{i}-trial{k}"
            for p in params["policies"]
            for i in range(len(params["action_sets"]))
            for k in range(params["n_trials"])
        }
    return expected


def test_dvc_repro_dry_in_a_git_clone_lists_every_stage(tmp_path: Path) -> None:
    """In a fresh git clone: nothing built yet, so every stage must be listed with its command.

    `--force` because dvc 3.67's plain `--dry` crashes when a stage's dependency is another
    stage's not-yet-built output (it hashes the missing file for the run cache); once the
    stages have run, plain `dvc repro --dry` works too (test_dvc_repro_runs_a_trial_in_a_git_clone).
    """
    clone = git_clone(tmp_path)
    assert not (clone / "dvc.lock").exists()
    result = _dvc(["repro", "--dry", "--force"], clone)
    assert result.returncode == 0, result.stderr
    listed = re.findall(r"Running stage '([^']+)':\n> (.+)", result.stdout)
    stages = dict(listed)
    assert set(stages) == expected_stages(PARAMS)
    order = [name for name, _ in listed]
    assert order.index("ground_truth") < order.index("table")
    assert max(i for i, n in enumerate(order) if n.startswith("learn@")) < order.index("table")
    seeds = spawn_seeds(PARAMS["root_seed"], PARAMS["n_trials"])
    for k, seed in enumerate(seeds):
        command = stages[f"collect@random-actions1-trial{k}"]
        assert f"--seed {seed} " in command and "--actions orbit,grasp" in command
        assert f"--out data/runs/dvc-random-orbit-grasp-t{k} " in command
    assert "--reuse-only" in stages["table"] and "--reuse-only" in stages["figures"]


# The same pipeline on a tiny budget: 4 actions per run, a coarse ORBIT-only ground truth.
TINY = {
    **PARAMS,
    "steps": 4,
    "every": 2,
    "ground_truth": {"actions": "orbit", "seed": 0, "step_deg": 30.0, "validate": 0},
}


@pytest.mark.slow
def test_dvc_repro_runs_a_trial_in_a_git_clone(tmp_path: Path) -> None:
    """`dvc repro` of one trial's chain (ground truth, collect, transform, learn) in a fresh
    clone, then up to date. One trial, not the whole pipeline: its 63 stages are 63 fresh Python
    processes, minutes of CI for what one chain shows (the table and figures stages run the same
    commands as tests/test_analyze_pipeline.py, and the listing test above checks their wiring)."""
    clone = git_clone(tmp_path, TINY)
    chain = [f"{kind}@imsl-actions0-trial0" for kind in ("collect", "transform", "learn")]
    result = _dvc(["repro", "ground_truth", *chain], clone)
    assert result.returncode == 0, result.stdout + result.stderr
    ran = set(re.findall(r"Running stage '([^']+)'", result.stdout))
    assert ran == {"ground_truth", *chain}
    run = clone / "data" / "runs" / "dvc-imsl-orbit-t0"
    for table in ("experiences", "features", "aspects", "atg_edges"):
        assert any((run / table).glob("part-*.parquet")), table
    # dvc.lock is written (not git-ignored) and is the only thing git sees change.
    assert _git(["status", "--porcelain"], clone).split() == ["??", "dvc.lock"]
    again = _dvc(["repro", "--dry", "ground_truth", *chain], clone)
    assert again.returncode == 0, again.stderr
    assert "Running stage" not in again.stdout
