"""The world as a Gymnasium environment: Gymnasium's own checker, one code path with collect,
documented behaviour for bad actions, and runs logged by the wrapper that our tools read."""

from __future__ import annotations

import hashlib
import json
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pyarrow as pa
import pytest
from gymnasium.error import InvalidAction, ResetNeeded
from gymnasium.utils.env_checker import check_env

import collect
from atglab.parts import read_table
from collect.__main__ import main
from collect.checks import load_config
from collect.env import ENV_ID, ARCubeEnv, InvalidActionWarning
from collect.logbook import RAW_TABLES, RunError
from collect.logging_wrapper import ExperienceLogger
from collect.settings import learner_config
from learn import Learner, replay_run

STEPS = 8
SEED = 5
# The one warning check_env gives: it recommends [-1, 1] boxes, ours are in the world's units
# (radians, metres) so that an action is exactly what the collector logs (docs/gym.md).
NORMALISED_BOX_ADVICE = "recommend using a symmetric and normalized space"


@pytest.fixture(scope="module")
def small_config(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("gymconfig") / "small.toml"
    path.write_text("commit_every = 3\n[world.camera]\nwidth = 160\nheight = 120\n")
    return path


def _digest(folder: Path) -> dict[str, str]:
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _recording(path: Path) -> list[tuple[str, pa.Table]]:
    """A recording's chunks without Rerun's row ids (time-based, so never equal between runs)."""
    import rerun as rr

    out = []
    for chunk in rr.chunk.RrdReader(path).stream():
        table = pa.Table.from_batches([chunk.to_record_batch()])
        table = table.drop_columns(["rerun.controls.RowId"]).replace_schema_metadata(None)
        out.append((str(chunk.entity_path), table))
    return out


def random_agent(env: gymnasium.Env, seed: int) -> None:
    """Our random policy's choices, made only through the Gymnasium API (obs, info, step)."""
    base = env.unwrapped
    learner = Learner(
        learner_config(base.config, "random"),
        reward=base.config.reward,
        actions=base.actions,
        seed=seed,
    )
    obs, info = env.reset(seed=seed)
    done = False
    while not done:
        selection = learner.select(info["aspect"], bool(obs["grasp"]), bool(obs.get("lifted")))
        obs, _, terminated, truncated, info = env.step(
            base.make_action(selection.action, selection.rho)
        )
        done = terminated or truncated


def assert_same_run(ours: Path, theirs: Path) -> None:
    """Every table, the manifest and checkpoints byte for byte, the recordings' contents."""
    for table in RAW_TABLES:
        assert read_table(theirs, table).equals(read_table(ours, table)), table
    a, b = _digest(ours), _digest(theirs)
    assert a.keys() == b.keys()
    parquet_and_json = [k for k in a if not k.endswith(".rrd")]
    assert {k: a[k] for k in parquet_and_json} == {k: b[k] for k in parquet_and_json}
    for rrd in sorted(k for k in a if k.endswith(".rrd")):
        mine, other = _recording(ours / rrd), _recording(theirs / rrd)
        assert [p for p, _ in mine] == [p for p, _ in other]
        assert all(x.equals(y) for (_, x), (_, y) in zip(mine, other, strict=True)), rrd


def test_registered_id_and_module_form(small_config) -> None:
    assert ENV_ID in gymnasium.registry and collect.__name__ == "collect"
    for env_id in (ENV_ID, f"collect:{ENV_ID}"):
        env = gymnasium.make(env_id, config=small_config, actions="orbit")
        assert isinstance(env.unwrapped, ARCubeEnv)
        assert env.unwrapped.action_types == ("ORBIT",)
        assert env.action_space["type"].n == 1
        env.close()
    env = gymnasium.make(ENV_ID, config=small_config)
    assert env.unwrapped.action_types == ("ORBIT", "GRASP", "RELEASE")
    # The names of action["type"]'s values, where Gymnasium users look for them.
    assert env.unwrapped.action_names == ("ORBIT", "GRASP", "RELEASE")
    assert env.metadata["action_names"] == ["ORBIT", "GRASP", "RELEASE"]
    assert env.unwrapped.get_action_meanings() == ["ORBIT", "GRASP", "RELEASE"]
    orbit = gymnasium.make(ENV_ID, config=small_config, actions="orbit")
    assert orbit.metadata["action_names"] == ["ORBIT"]
    assert ARCubeEnv.metadata.get("action_names") is None  # per instance, not the class's
    assert set(env.observation_space.keys()) == {"tags", "grasp"}
    env.close()


def _check(env: gymnasium.Env) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    # check_env samples actions without the mask: a RELEASE while not grasping is its no-op,
    # warned about as for any agent.
    return [
        str(w.message)
        for w in caught
        if NORMALISED_BOX_ADVICE not in str(w.message) and w.category is not InvalidActionWarning
    ]


def test_gymnasium_check_env_passes(small_config) -> None:
    env = gymnasium.make(ENV_ID, config=small_config, render_mode="rgb_array")
    assert _check(env) == []
    env.close()


def test_gymnasium_check_env_passes_with_images_and_wrenches(small_config) -> None:
    env = gymnasium.make(
        ENV_ID, config=small_config, images=True, wrenches=True, render_mode="rgb_array"
    )
    assert _check(env) == []
    obs, _ = env.reset(seed=1)
    assert obs["rgb"].shape == (120, 160, 3) and obs["depth"].dtype == np.uint16
    assert np.array_equal(env.render(), obs["rgb"])
    env.close()


def test_logged_random_agent_equals_collect_random(tmp_path, small_config) -> None:
    """One code path for the world: the same tables, manifest, checkpoints and recordings."""
    name = f"random-orbit-grasp-seed{SEED}"
    ours = tmp_path / "collect" / "runs" / name
    args = ["--steps", str(STEPS), "--seed", str(SEED), "--policy", "random"]
    assert main([*args, "--config", str(small_config), "--out", str(ours), "--quiet"]) == 0
    env = gymnasium.make(
        ENV_ID, config=load_config(small_config), max_steps=STEPS, selection="random"
    )
    logged = ExperienceLogger(env, tmp_path / "gym" / "runs" / "random-orbit-grasp-seed{seed}")
    # A first, cut-short episode: the second must not depend on what the world did before.
    logged.reset(seed=9)
    for _ in range(2):
        logged.step(env.unwrapped.make_action("ORBIT", [2.0]))
    random_agent(logged, SEED)
    logged.close()
    cut = tmp_path / "gym" / "runs" / "random-orbit-grasp-seed9"
    assert json.loads((cut / "manifest.json").read_text())["status"] == "interrupted"
    assert len(read_table(cut, "experiences")) == 2

    theirs = tmp_path / "gym" / "runs" / name
    assert_same_run(ours, theirs)
    # ... and our tools read it: replay reproduces the logged rewards, DuckDB sees the run.
    replay_run(theirs, load_config(small_config).reward, check=True)  # the run's own reward
    from analyze.sql import query, refresh_views

    db = tmp_path / "gym" / "atg.duckdb"
    refresh_views(db, tmp_path / "gym" / "runs")
    rows = query("SELECT run_id, count(*) AS n FROM experiences GROUP BY ALL ORDER BY 1", db)
    assert rows.to_pylist() == [{"run_id": name, "n": STEPS}, {"run_id": cut.name, "n": 2}]


LIFT_ACTIONS = "orbit,grasp,lift,place"
# Seed 1's random policy grasps (held), releases, grasps again (held), lifts and places within
# its first five actions (small camera); a centred grasp holds at its start.
LIFT_SEED = 1
CENTRED_GRASP = [0.0, 0.0, 0.05]


def test_the_lift_set_grows_the_spaces_and_keeps_the_shared_indices(small_config) -> None:
    env = gymnasium.make(ENV_ID, config=small_config, actions=LIFT_ACTIONS)
    base = env.unwrapped
    assert base.action_types == ("ORBIT", "GRASP", "RELEASE", "LIFT", "PLACE")
    assert env.metadata["action_names"] == list(base.action_types)
    assert set(env.action_space.keys()) == {"type", "theta", "rho", "psi"}
    assert env.action_space["type"].n == 5
    psi = env.action_space["psi"]
    assert (psi.low.tolist(), psi.high.tolist(), psi.dtype) == ([-np.pi], [np.pi], np.float64)
    assert set(env.observation_space.keys()) == {"tags", "grasp", "lifted"}
    assert base.make_action("PLACE", [-1.0])["psi"].tolist() == [-1.0]
    assert set(base.make_action("LIFT")) == {"type", "theta", "rho", "psi"}
    env.close()
    default = gymnasium.make(ENV_ID, config=small_config)
    assert set(default.action_space.keys()) == {"type", "theta", "rho"}
    default.unwrapped.reset(seed=LIFT_SEED)
    with pytest.raises(InvalidAction, match="'psi' is unknown"):
        default.unwrapped.step({**default.unwrapped.make_action("ORBIT", [0.0]), "psi": [0.0]})
    default.close()


def test_gymnasium_check_env_passes_with_lift_and_place(small_config) -> None:
    env = gymnasium.make(ENV_ID, config=small_config, actions=LIFT_ACTIONS)
    assert _check(env) == []
    env.close()


def test_grasp_lift_place_and_the_unavailable_ones(small_config) -> None:
    env = gymnasium.make(ENV_ID, config=small_config, actions=LIFT_ACTIONS, max_steps=10)
    base = env.unwrapped
    obs, info = env.reset(seed=LIFT_SEED)
    assert info["action_mask"]["type"].tolist() == [1, 1, 0, 0, 0] and not info["lifted"]
    with pytest.warns(InvalidActionWarning, match="LIFT is not available while not grasping"):
        _, reward, _, _, info = env.step(base.make_action("LIFT"))
    assert (reward, info["experience"], base.steps_done) == (0.0, None, 0)
    obs, *_, info = env.step(base.make_action("GRASP", CENTRED_GRASP))
    assert (obs["grasp"], obs["lifted"]) == (1, 0) and info["aspect"].endswith("| grasp")
    assert info["action_mask"]["type"].tolist() == [0, 0, 1, 1, 0]
    obs, *_, info = env.step(base.make_action("LIFT"))
    assert (obs["grasp"], obs["lifted"], info["lifted"]) == (1, 1, True)
    assert info["aspect"].endswith("| grasp lifted") and info["experience"]["rho"] == []
    assert info["action_mask"]["type"].tolist() == [0, 0, 0, 0, 1]
    for name in ("LIFT", "RELEASE", "ORBIT"):
        info = env.step(base.make_action(name, [0.0] if name == "ORBIT" else []))[4]
        assert info["invalid_action"] == (f"{name} is not available while lifted; available: PLACE")
    obs, *_, info = env.step(base.make_action("PLACE", [-np.pi / 2]))
    row = info["experience"]
    assert (row["action"], row["rho"], obs["grasp"], obs["lifted"]) == (
        "PLACE",
        [-np.pi / 2],
        0,
        0,
    )
    assert base.steps_done == 3 and info["action_mask"]["type"].tolist() == [1, 1, 0, 0, 0]
    strict = gymnasium.make(
        ENV_ID, config=small_config, actions=LIFT_ACTIONS, invalid_action="raise"
    )
    strict.reset(seed=LIFT_SEED)
    with pytest.raises(InvalidAction, match="LIFT is not available while not grasping"):
        strict.step(strict.unwrapped.make_action("LIFT"))
    strict.close()
    env.close()


def test_logged_random_agent_with_lift_and_place_equals_collect(tmp_path, small_config) -> None:
    steps = 6
    pattern = "random-orbit-grasp-lift-place-seed{seed}"
    name = pattern.format(seed=LIFT_SEED)
    ours = tmp_path / "collect" / "runs" / name
    args = ["--steps", str(steps), "--seed", str(LIFT_SEED), "--policy", "random"]
    args += ["--actions", LIFT_ACTIONS, "--config", str(small_config)]
    assert main([*args, "--out", str(ours), "--quiet"]) == 0
    env = gymnasium.make(
        ENV_ID,
        config=load_config(small_config),
        actions=LIFT_ACTIONS,
        max_steps=steps,
        selection="random",
    )
    logged = ExperienceLogger(env, tmp_path / "gym" / "runs" / pattern)
    random_agent(logged, LIFT_SEED)
    logged.close()
    theirs = tmp_path / "gym" / "runs" / name
    actions = read_table(theirs, "experiences").column("action").to_pylist()
    assert {"LIFT", "PLACE", "RELEASE"} <= set(actions)  # every type the set has, once at least
    assert_same_run(ours, theirs)
    replay_run(theirs, load_config(small_config).reward, check=True)


def test_info_carries_the_experience_and_reward_options(small_config) -> None:
    env = gymnasium.make(ENV_ID, config=small_config, actions="orbit", max_steps=3)
    obs, info = env.reset(seed=2)
    assert info["experience"] is None and info["action_mask"]["type"].tolist() == [1]
    obs, reward, terminated, truncated, info = env.step(env.unwrapped.make_action("ORBIT", [1.0]))
    row = info["experience"]
    assert row["action"] == "ORBIT" and row["rho"] == [1.0] and row["selection"] == "agent"
    assert row["aspect_after"] == info["aspect"] and reward == row["reward"] == 1.0
    assert row["sim_time_end"] > row["sim_time_start"] and not terminated and not truncated
    assert obs["tags"].tolist() == [int(f"ARtag:{i}" in info["aspect"]) for i in range(6)]
    # theta = pi is accepted (the box is closed) and executed as the same angle, -pi.
    _, _, _, _, info = env.step(env.unwrapped.make_action("ORBIT", [np.pi]))
    assert info["experience"]["rho"] == [-np.pi]
    zero = gymnasium.make(ENV_ID, config=small_config, actions="orbit", intrinsic_reward=False)
    zero.reset(seed=2)
    _, reward, _, _, info = zero.step(zero.unwrapped.make_action("ORBIT", [1.0]))
    assert reward == 0.0 and info["experience"]["reward"] == 1.0  # still logged as collect does
    env.close()
    zero.close()


def test_bad_actions_have_the_documented_behaviour_and_leave_the_run_alone(
    tmp_path, small_config
) -> None:
    out = tmp_path / "runs" / "agent-seed3"
    inner = gymnasium.make(ENV_ID, config=small_config, max_steps=4)
    env = ExperienceLogger(inner, tmp_path / "runs" / "agent-seed{seed}", refresh_database=False)
    base = env.unwrapped
    with pytest.raises(ResetNeeded, match="reset"):
        env.step(base.make_action("ORBIT", [0.0]))
    obs, info = env.reset(seed=3)
    assert not out.joinpath("experiences").exists()  # nothing committed yet
    before = _digest(out)

    # Unavailable: a flagged no-op, nothing logged, the budget untouched, warned about once.
    with pytest.warns(InvalidActionWarning, match="RELEASE is not available while not grasp"):
        obs2, reward, terminated, truncated, info = env.step(base.make_action("RELEASE"))
    assert "RELEASE is not available while not grasping" in info["invalid_action"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the second no-op is flagged in info alone
        assert env.step(base.make_action("RELEASE"))[4]["invalid_action"]
    assert (reward, terminated, truncated, info["experience"], base.steps_done) == (
        0.0,
        False,
        False,
        None,
        0,
    )
    assert all(np.array_equal(obs[k], obs2[k]) for k in obs)
    # Outside the space: an error naming the key and the value; nothing runs.
    bad = [
        ({"type": 3, "theta": [0.0], "rho": [0, 0, 0]}, "action\\['type'\\] = 3"),
        ({**base.make_action("ORBIT", [0.0]), "theta": [4.0]}, "action\\['theta'\\]\\[0\\] = 4.0"),
        ({**base.make_action("GRASP", [0, 0, 0]), "rho": [0, 0, 9]}, "action\\['rho'\\]\\[2\\]"),
        ({**base.make_action("ORBIT", [0.0]), "theta": [np.nan]}, "finite"),
        ({"type": 0, "theta": [0.0]}, "'rho' is missing"),
        ("ORBIT", "is a dict"),
    ]
    for action, message in bad:
        with pytest.raises(InvalidAction, match=message):
            env.step(action)
    assert base.steps_done == 0 and _digest(out) == before

    strict = gymnasium.make(ENV_ID, config=small_config, invalid_action="raise")
    strict.reset(seed=3)
    with pytest.raises(InvalidAction, match="RELEASE is not available"):
        strict.step(strict.unwrapped.make_action("RELEASE"))
    strict.close()

    for _ in range(4):
        *_, truncated, info = env.step(base.make_action("ORBIT", [0.5]))
    assert truncated and base.steps_done == 4
    finished = _digest(out)
    assert json.loads((out / "manifest.json").read_text())["status"] == "complete"
    with pytest.raises(ResetNeeded, match="episode ended"):
        env.step(base.make_action("ORBIT", [0.5]))
    assert _digest(out) == finished
    assert len(read_table(out, "experiences")) == 4
    # A bad seed, and a second episode into the same folder, are refused before anything moves.
    with pytest.raises(ValueError, match="seed must be a non-negative int"):
        env.reset(seed=-1)
    assert not (tmp_path / "runs" / "agent-seed-1").exists()
    with pytest.raises(RunError, match="run exists"):
        env.reset(seed=3)
    assert _digest(out) == finished
    env.close()


def test_a_second_writer_of_the_same_run_is_refused(tmp_path, small_config) -> None:
    out = tmp_path / "runs" / "agent-seed{seed}"
    first = ExperienceLogger(gymnasium.make(ENV_ID, config=small_config), out)
    second = ExperienceLogger(gymnasium.make(ENV_ID, config=small_config), out, force=True)
    first.reset(seed=3)
    before = _digest(tmp_path / "runs" / "agent-seed3")
    with pytest.raises(RunError, match="another collector is writing"):
        second.reset(seed=3)
    assert _digest(tmp_path / "runs" / "agent-seed3") == before
    first.close()
    second.close()


def test_reset_without_seed_draws_trial_seeds_deterministically(small_config) -> None:
    env = gymnasium.make(ENV_ID, config=small_config, actions="orbit").unwrapped
    env.reset(seed=7)
    first = [env.reset()[1]["trial_seed"] for _ in range(2)]
    env.reset(seed=7)
    again = [env.reset()[1]["trial_seed"] for _ in range(2)]
    assert first == again and len(set(first)) == 2 and 7 not in first
    env.close()


def test_example_agents_log_runs_the_error_trace_reads(tmp_path, small_config) -> None:
    """docs/examples/gym_agents.py: both agents, a few steps each, logged and traced."""
    import importlib.util

    from analyze.scores.error_trace import trace_run

    path = Path(__file__).resolve().parents[1] / "docs" / "examples" / "gym_agents.py"
    spec = importlib.util.spec_from_file_location("gym_agents", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    for name, agent in example.AGENTS.items():
        env = gymnasium.make(ENV_ID, config=small_config, max_steps=6)
        logged = ExperienceLogger(env, tmp_path / "runs" / f"{name}-seed{{seed}}", policy=name)
        agent(logged, 4)
        info, trace = trace_run(logged.run_dir)
        assert (info.policy, info.status, trace.n) == (name, "complete", 6)
        assert trace.reproduces_log


@pytest.mark.slow
def test_killed_agent_leaves_only_whole_committed_segments(tmp_path, small_config) -> None:
    """SIGKILL mid-run: the committed segments read back whole, as for a killed collect run."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from collect.logbook import RunDir

    out = tmp_path / "runs" / "agent-seed2"
    code = (
        "import gymnasium, collect\n"
        "from collect.logging_wrapper import ExperienceLogger\n"
        f"env = gymnasium.make({ENV_ID!r}, config={str(small_config)!r}, max_steps=10000)\n"
        f"env = ExperienceLogger(env, {str(out)!r}, refresh_database=False)\n"
        "env.reset(seed=2)\n"
        "while True:\n"
        "    env.step(env.unwrapped.make_action('ORBIT', [1.0]))\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], env=dict(os.environ))
    run = RunDir(out)
    deadline = time.monotonic() + 240
    try:
        while time.monotonic() < deadline:
            if run.manifest_path.exists() and run.read_manifest().steps_committed >= 6:
                break
            assert proc.poll() is None, "the agent died on its own"
            time.sleep(0.2)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    manifest = run.read_manifest()
    assert manifest.status == "running" and manifest.steps_committed >= 6
    tables = run.verify(manifest)  # every committed part reads back whole
    assert tables["experiences"].num_rows == manifest.steps_committed
    assert tables["experiences"].column("step").to_pylist() == list(range(manifest.steps_committed))
