"""The world driver on the real world: actions in, percepts out, the rows a run logs."""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from atglab.parts import read_table
from atglab.schemas import TABLES
from collect import StepRows, WorldDriver
from collect.__main__ import main
from collect.checks import load_config
from collect.world import World

SEED = 5
STEPS = 8


@pytest.fixture(scope="module")
def small_config(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("driverconfig") / "small.toml"
    path.write_text("commit_every = 4\n[world.camera]\nwidth = 160\nheight = 120\n")
    return path


def test_a_runs_actions_through_the_driver_give_its_world_rows(tmp_path, small_config) -> None:
    """Everything a collect run logs but the experiences row comes from the driver alone."""
    run = tmp_path / "run"
    args = ["--steps", str(STEPS), "--seed", str(SEED), "--policy", "random", "--quiet"]
    assert main([*args, "--config", str(small_config), "--out", str(run), "--no-recording"]) == 0
    run_id = json.loads((run / "manifest.json").read_text())["run_id"]
    experiences = read_table(run, "experiences").to_pylist()
    assert {r["action"] for r in experiences} >= {"ORBIT", "GRASP"}  # both kinds exercised
    rows = StepRows()
    config = load_config(small_config)
    with ThreadPoolExecutor(max_workers=1) as worker, World(config.world, seed=SEED) as world:
        driver = WorldDriver(world, run_id=run_id, worker=worker)
        first = driver.look()
        assert first.step == -1 and first.result is None
        rows.extend(first.rows)
        for row in experiences:
            assert driver.aspect == row["aspect_before"]
            seen = driver.act(row["action"], row["rho"])
            assert (seen.step, seen.aspect) == (row["step"], row["aspect_after"])
            assert seen.result is not None and seen.result.action == row["action"]
            rows.extend(seen.rows)
        rows.resolve()
    for name in ("frames", "wrenches", "poses"):
        logged = pa.Table.from_pylist(getattr(rows, name), schema=TABLES[name])
        assert logged.equals(read_table(run, name)), name


def test_without_a_worker_no_rows_and_a_restart_perceives_from_step_minus_one(small_config):
    config = load_config(small_config)
    with World(config.world, seed=SEED) as world:
        driver = WorldDriver(world)
        first = driver.look()
        assert first.rows == StepRows() and first.frame.step == -1
        assert first.percept.centre is not None  # a tag seen: actions aim at its estimate now
        np.testing.assert_array_equal(driver.centre, first.percept.centre)
        seen = driver.act("ORBIT", (0.5,))
        assert seen.step == 0 and seen.rows == StepRows()
        assert driver.observation is seen.observation and driver.frame is seen.frame
        # execute() acts without observing: nothing perceived, the step count unchanged.
        result = driver.execute("ORBIT", (0.3,))
        assert result.action == "ORBIT" and driver.observation is seen.observation
        assert driver.next_step == 1
        # A used perception refuses step -1; a restart gives a fresh one.
        with pytest.raises(ValueError, match="increasing step order"):
            driver.perception.observe(seen.frame)
        driver.restart(world.object_position())
        assert (driver.next_step, driver.aspect, driver.observation) == (-1, "", None)
        again = driver.look()
        assert again.step == -1 and again.aspect == driver.aspect != ""
