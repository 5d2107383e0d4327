"""The Executor contract (inline, local pool, Ray) on one small real plan, and worker deaths.

Every executor runs the same plan of real trials (the real collector, tiny budgets); their runs
must be byte-identical. A worker SIGKILLed in the middle of a run (DieOnce, tests/conftest.py)
must be retried, resume the run, and end byte-identical too. Ray tests skip without Ray.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

from analyze.trials import options as cli_options
from analyze.trials import runner as trials
from analyze.trials.runner import (
    InlineExecutor,
    LocalProcessPool,
    TrialError,
    TrialTask,
    decide,
    plan_trials,
    run_trial_task,
    run_trials,
)
from atglab.config_io import ConfigError
from atglab.parts import list_parts, read_table
from atglab.version import code_version
from collect.settings import CollectConfig

STEPS = 6
CONFIG = CollectConfig(commit_every=2)  # three segments: a death after the first leaves a gap
POLICIES = ("imsl", "random")


def _plan(root: Path):
    return plan_trials(POLICIES, 1, STEPS, ("ORBIT",), 11, root)


def _tables(run_dir: Path) -> dict:
    return {t: read_table(run_dir, t) for t in ("experiences", "frames", "wrenches", "poses")}


def _run_bytes(run_dir: Path) -> dict[str, bytes]:
    """Every committed part of the raw tables, byte for byte."""
    return {
        f"{table}/{part.name}": part.read_bytes()
        for table in ("experiences", "frames", "wrenches", "poses")
        for part in list_parts(run_dir, table)
    }


def _executor(name: str, request: pytest.FixtureRequest):
    if name == "inline":
        return InlineExecutor()
    if name == "pool":
        return LocalProcessPool(2)
    request.getfixturevalue("ray_local")  # skips without Ray
    from analyze.trials.ray_executor import RayExecutor

    return RayExecutor()


@pytest.fixture(scope="module")
def reference_dirs(tmp_path_factory) -> dict[str, Path]:
    """The plan run inline: the runs every executor must reproduce."""
    root = tmp_path_factory.mktemp("reference")
    run_trials(POLICIES, 1, STEPS, ("ORBIT",), 11, root, InlineExecutor(), CONFIG, progress=False)
    return {spec.run_dir.name: spec.run_dir for spec in _plan(root)}


@pytest.fixture(scope="module")
def reference(reference_dirs) -> dict[str, dict[str, bytes]]:
    return {name: _run_bytes(path) for name, path in reference_dirs.items()}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["inline", "pool", "ray"])
def test_every_executor_runs_the_plan_to_the_same_bytes(name, request, tmp_path, reference):
    executor = _executor(name, request)
    runs = run_trials(
        POLICIES, 1, STEPS, ("ORBIT",), 11, tmp_path, executor, CONFIG, progress=False
    )
    assert [r.run_dir.name for r in runs] == list(reference)  # task order
    for run in runs:
        assert _run_bytes(run.run_dir) == reference[run.run_dir.name], run.run_dir.name


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pool", "ray"])
def test_a_worker_killed_mid_run_is_retried_and_gives_the_same_runs(
    name, request, tmp_path, reference_dirs, die_once
):
    executor = _executor(name, request)
    marker = tmp_path / "died"
    specs = _plan(tmp_path / "runs")
    tasks = [TrialTask(spec, CONFIG, "collect", code_version()) for spec in specs]
    done = list(executor.map(die_once(run_trial_task, marker, after_commits=1), tasks))
    assert marker.exists(), "the fault was never injected"
    assert done == [spec.run_dir for spec in specs]
    for spec in specs:
        assert decide(spec, CONFIG) == "reuse"  # complete
        # Tables, not part files: the pool SIGTERMs the other worker when one dies, and a run
        # stopped by SIGTERM commits the actions it has (a shorter segment), so its parts can
        # split the same rows differently. Results computed from the tables are byte-equal.
        mine, theirs = _tables(spec.run_dir), _tables(reference_dirs[spec.run_dir.name])
        assert mine.keys() == theirs.keys()
        for table in mine:
            assert mine[table].equals(theirs[table]), f"{spec.run_dir.name}: {table}"


def test_a_rerun_task_resumes_the_run_its_dead_worker_started(tmp_path, spec_manifest) -> None:
    # The planner said "collect"; a worker died after writing the manifest. The retry must
    # resume that run, not refuse the folder that now exists (no simulation needed to decide).
    spec = _plan(tmp_path)[0]
    spec_manifest(spec, CONFIG, status="running")
    assert trials._redecide(TrialTask(spec, CONFIG, "collect")) == "resume"
    spec_manifest(spec, CONFIG, status="complete")
    assert trials._redecide(TrialTask(spec, CONFIG, "collect")) == "reuse"
    spec_manifest(spec, CONFIG, status="running", seed=spec.seed + 1)
    with pytest.raises(TrialError, match="seed"):
        trials._redecide(TrialTask(spec, CONFIG, "collect"))  # someone else's run: refused
    assert trials._redecide(TrialTask(spec, CONFIG, "overwrite")) == "overwrite"


def test_a_task_from_other_code_is_refused(tmp_path) -> None:
    spec = _plan(tmp_path)[0]
    with pytest.raises(TrialError, match="same tree on every node"):
        run_trial_task(TrialTask(spec, CONFIG, "collect", code="0.0.0+other"))
    assert not spec.run_dir.exists()


@pytest.mark.slow
def test_ray_executor_keeps_order_and_raises_the_task_error(ray_local) -> None:
    from analyze.trials.ray_executor import RayExecutor

    executor = RayExecutor()
    assert list(executor.map(math.sqrt, [4.0, 1.0, 9.0])) == [2.0, 1.0, 3.0]
    assert sum(executor.placement.values()) == 3
    with pytest.raises(ValueError, match="math domain error"):
        list(executor.map(math.sqrt, [1.0, -1.0]))


def test_ray_missing_is_one_line_naming_the_extra(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now fails, as without the extra
    args = _args(kind="ray")
    with pytest.raises(TrialError, match=r'pip install -e "\.\[cluster\]"'):
        cli_options.executor_from_args(args)
    with pytest.raises(TrialError, match="--address .* needs --executor ray"):
        cli_options.executor_from_args(_args(kind="local", address="auto"))


def test_object_store_run_roots_are_refused_with_one_line() -> None:
    for root in ("s3://bucket/runs", "gs://bucket/runs"):
        with pytest.raises(TrialError, match="not supported") as info:
            trials.run_root(root)
        assert "\n" not in str(info.value) and root in str(info.value)
    assert trials.run_root("data/runs").is_absolute()


def _args(**given):
    import argparse

    defaults = {"kind": "local", "address": None, "workers": 2, "cpus_per_task": 1.0}
    return argparse.Namespace(**(defaults | given))


def test_table_and_figures_take_the_executor_from_their_config_file(tmp_path) -> None:
    path = tmp_path / "trials.toml"
    path.write_text('commit_every = 10\n[executor]\nkind = "ray"\naddress = "auto"\n')
    config, settings = cli_options.load_trial_config(path)
    assert settings == cli_options.ExecutorSettings(kind="ray", address="auto")
    assert config.commit_every == 10  # the rest is the runs' collect config, without [executor]
    path.write_text('[executor]\nkind = "slurm"\n')
    with pytest.raises(ConfigError, match=r"trials.toml: executor: kind must be one of local"):
        cli_options.load_trial_config(path)
    path.write_text("[executor]\nworkers = 2\n")
    with pytest.raises(ConfigError, match="unknown config field 'executor.workers'"):
        cli_options.load_trial_config(path)
