"""The dvc pipeline: params.yaml agrees with the seeding, dvc.yaml with params, dvc lists it all."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

from analyze.trials import run_name, seeds_yaml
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
    env = dict(os.environ, DVC_NO_ANALYTICS="1")
    return subprocess.run(
        [sys.executable, "-m", "dvc", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_dvc_repro_dry_lists_every_stage(tmp_path: Path) -> None:
    """In a fresh copy: nothing built yet, so every stage must be listed with its command.

    `--force` because dvc 3.67's plain `--dry` crashes when a stage's dependency is another
    stage's not-yet-built output (it hashes the missing file for the run cache); once the
    pipeline has run, plain `dvc repro --dry` works too.
    """
    for name in ("dvc.yaml", "params.yaml", ".dvcignore"):
        shutil.copy(REPO / name, tmp_path / name)
    assert _dvc(["init", "--no-scm", "-q", "--force"], tmp_path).returncode == 0
    result = _dvc(["repro", "--dry", "--force"], tmp_path)
    assert result.returncode == 0, result.stderr
    listed = re.findall(r"Running stage '([^']+)':\n> (.+)", result.stdout)
    stages = dict(listed)
    expected = {"ground_truth", "table", "figures"}
    for kind in ("collect", "transform", "learn"):
        expected |= {
            f"{kind}@{p}-actions{i}-trial{k}"
            for p in PARAMS["policies"]
            for i in range(len(PARAMS["action_sets"]))
            for k in range(PARAMS["n_trials"])
        }
    assert set(stages) == expected
    order = [name for name, _ in listed]
    assert order.index("ground_truth") < order.index("table")
    assert max(i for i, n in enumerate(order) if n.startswith("learn@")) < order.index("table")
    seeds = spawn_seeds(PARAMS["root_seed"], PARAMS["n_trials"])
    for k, seed in enumerate(seeds):
        command = stages[f"collect@random-actions1-trial{k}"]
        assert f"--seed {seed} " in command and "--actions orbit,grasp" in command
        assert f"--out data/runs/dvc-random-orbit-grasp-t{k} " in command
    assert "--reuse-only" in stages["table"] and "--reuse-only" in stages["figures"]
