"""Trial planning, seeding and reuse decisions, and the executors (no simulation here)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from analyze.trials.runner import (
    InlineExecutor,
    LocalProcessPool,
    TrialError,
    decide,
    plan_trials,
    run_trials,
    seeds_yaml,
)
from atglab.seeding import spawn_seeds
from collect.settings import CollectConfig

CONFIG = CollectConfig()


def test_trials_are_paired_and_seeded_from_one_root(tmp_path: Path) -> None:
    specs = plan_trials(("imsl", "random"), 3, 40, ("ORBIT",), 7, tmp_path)
    seeds = spawn_seeds(7, 3)
    assert [(s.policy, s.trial, s.seed) for s in specs] == [
        (p, k, seeds[k]) for k in range(3) for p in ("imsl", "random")
    ]
    assert specs[0].run_dir == tmp_path / "trial-imsl-orbit-t0"
    grasp = plan_trials(("imsl",), 1, 40, ("ORBIT", "GRASP"), 7, tmp_path, prefix="dvc")
    assert grasp[0].run_dir.name == "dvc-imsl-orbit-grasp-t0" and grasp[0].seed == seeds[0]
    # Trial k's seed does not depend on how many trials there are; another root changes them.
    assert plan_trials(("imsl",), 5, 40, ("ORBIT",), 7, tmp_path)[2].seed == seeds[2]
    assert plan_trials(("imsl",), 3, 40, ("ORBIT",), 8, tmp_path)[2].seed != seeds[2]


def test_decide_reuses_resumes_or_refuses(tmp_path: Path, spec_manifest) -> None:
    spec = plan_trials(("imsl",), 1, 40, ("ORBIT",), 0, tmp_path)[0]
    assert decide(spec, CONFIG) == "collect"
    spec_manifest(spec, CONFIG)
    assert decide(spec, CONFIG) == "reuse"
    spec_manifest(spec, CONFIG, status="interrupted")
    assert decide(spec, CONFIG) == "resume"
    spec_manifest(spec, CONFIG, seed=spec.seed + 1)
    with pytest.raises(TrialError, match=f"seed {spec.seed + 1}, wanted {spec.seed}"):
        decide(spec, CONFIG)
    assert decide(spec, CONFIG, force=True) == "overwrite"
    spec_manifest(spec, CONFIG, config={"commit_every": 5})
    with pytest.raises(TrialError, match="config"):
        decide(spec, CONFIG)
    (spec.run_dir / "manifest.json").unlink()
    assert decide(spec, CONFIG) == "collect"  # an empty folder is as good as none
    (spec.run_dir / "notes.txt").write_text("mine")
    with pytest.raises(TrialError, match="not empty and has no manifest"):
        decide(spec, CONFIG)  # a folder with something else in it is never overwritten silently


def test_run_trials_checks_every_folder_before_running_any(tmp_path: Path, spec_manifest) -> None:
    specs = plan_trials(("imsl", "random"), 2, 40, ("ORBIT",), 0, tmp_path)
    for spec in specs:
        spec_manifest(spec, CONFIG)

    def run(**flags):
        plan = (("imsl", "random"), 2, 40, ("ORBIT",), 0, tmp_path, InlineExecutor(), CONFIG)
        return run_trials(*plan, progress=False, **flags)

    runs = run()
    assert [r.run_dir for r in runs] == [s.run_dir for s in specs] and all(r.reused for r in runs)
    spec_manifest(specs[-1], CONFIG, steps=41)
    with pytest.raises(TrialError, match="steps 41, wanted 40"):
        run()
    (specs[-1].run_dir / "manifest.json").unlink()
    specs[-1].run_dir.rmdir()
    with pytest.raises(TrialError, match="reuse-only"):
        run(reuse_only=True)


def test_executors_keep_task_order_and_raise_worker_errors() -> None:
    tasks = [4.0, 1.0, 9.0]
    assert list(InlineExecutor().map(math.sqrt, tasks)) == [2.0, 1.0, 3.0]
    pool = LocalProcessPool(2)
    assert list(pool.map(math.sqrt, tasks)) == [2.0, 1.0, 3.0]
    with pytest.raises(ValueError, match="math domain error"):
        list(pool.map(math.sqrt, [1.0, -1.0]))
    with pytest.raises(ValueError, match="start_method"):
        LocalProcessPool(2, start_method="fork")  # MuJoCo/EGL state must not be forked
    with pytest.raises(ValueError, match="workers"):
        LocalProcessPool(0)


def test_seeds_yaml_lists_the_spawned_seeds() -> None:
    text = seeds_yaml(3, 2)
    a, b = spawn_seeds(3, 2)
    assert text.splitlines()[0] == "root_seed: 3"
    assert f"- {{t: 0, seed: {a}}}" in text and f"- {{t: 1, seed: {b}}}" in text
