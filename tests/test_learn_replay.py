"""`learn replay`: determinism, reward side by side, reproduction of the log, bad input."""

import math
import subprocess
import sys
from pathlib import Path

import duckdb
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from atglab.config_io import to_dict
from atglab.parts import read_table, write_part
from atglab.schemas import EXPERIENCES
from bench.standin import make_standin, rollout
from learn import Learner, LearnerConfig, replay_run
from learn.__main__ import main

REPO = Path(__file__).resolve().parents[1]


def _log(steps=120, reward="diffvar", config=None, actions=("ORBIT", "GRASP")):
    config = config or LearnerConfig()
    aspect, env = make_standin(4)
    return rollout(Learner(config, reward=reward, actions=actions, seed=4), env, aspect, steps)


def _run_dir(tmp_path, table, name="run"):
    run_dir = tmp_path / name
    half = table.num_rows // 2  # two parts, as a collector writes them, so replay concatenates
    write_part(run_dir, "experiences", 0, table.slice(0, half))
    write_part(run_dir, "experiences", 1, table.slice(half))
    return run_dir


def _outputs(run_dir):
    return {
        p.relative_to(run_dir).as_posix(): p.read_bytes()
        for p in sorted(run_dir.rglob("*"))
        if p.is_file() and p.parts[len(run_dir.parts)] != "experiences"
    }


def test_replay_is_byte_identical(tmp_path):
    table = _log()
    a, b = _run_dir(tmp_path, table, "a"), _run_dir(tmp_path, table, "b")
    assert main(["replay", str(a), "--reward", "diffvar"]) == 0
    first = _outputs(a)
    assert main(["replay", str(a), "--reward", "diffvar"]) == 0
    assert main(["replay", str(b), "--reward", "diffvar"]) == 0
    assert _outputs(a) == first == _outputs(b)
    assert sorted(first) == [
        "atg/diffvar.dot",
        "atg/diffvar.json",
        "atg_edges/part-00000.parquet",
        "atg_nodes/part-00000.parquet",
        "values/part-00000.parquet",
    ]


@pytest.mark.parametrize("reward", ["diffvar", "infogain", "novelty"])
def test_replay_with_the_run_reward_reproduces_the_logged_columns(tmp_path, reward):
    config = LearnerConfig(alpha=0.4, gamma=0.7, rule="coverage")
    run_dir = _run_dir(tmp_path, _log(reward=reward, config=config))
    replay_run(run_dir, reward, config, check=True)  # raises ReplayMismatch otherwise
    values = read_table(run_dir, "values")
    logged = read_table(run_dir, "experiences")
    assert values.column("reward").equals(logged.column("reward"))
    assert values.column("q").equals(logged.column("value"))


def test_two_rewards_same_structure_different_values_side_by_side(tmp_path):
    run_dir = _run_dir(tmp_path, _log())
    assert main(["replay", str(run_dir), "--reward", "diffvar"]) == 0
    assert main(["replay", str(run_dir), "--reward", "novelty"]) == 0
    edges = read_table(run_dir, "atg_edges").to_pylist()
    key = ("aspect_from", "action", "aspect_to")
    dv, nv = (
        {tuple(e[k] for k in key): e for e in edges if e["reward_fn"] == fn}
        for fn in ("diffvar", "novelty")
    )
    assert dv.keys() == nv.keys() and len(dv) > 10
    assert all(dv[k]["n"] == nv[k]["n"] and dv[k]["mu"] == nv[k]["mu"] for k in dv)
    assert [dv[k]["value"] for k in dv] != [nv[k]["value"] for k in dv]
    glob = (tmp_path / "*" / "atg_edges" / "**" / "*.parquet").as_posix()
    query = f"SELECT reward_fn, count(*) FROM read_parquet('{glob}') GROUP BY 1"
    counts = duckdb.sql(query).fetchall()
    assert dict(counts) == {"diffvar": len(dv), "novelty": len(nv)}


def test_check_fails_when_replaying_another_reward(tmp_path, capsys):
    run_dir = _run_dir(tmp_path, _log())
    assert main(["replay", str(run_dir), "--reward", "novelty", "--check"]) == 1
    assert "column 'reward'" in capsys.readouterr().err
    assert _outputs(run_dir) == {}


def _with(table, column, row, value):
    values = table.column(column).to_pylist()
    values[row] = value
    index = table.schema.get_field_index(column)
    return table.set_column(index, column, pa.array(values, type=table.schema.field(column).type))


def _bad_tables():
    good = _log(steps=20)
    steps = good.column("step").to_pylist()
    yield "missing column", good.drop_columns(["aspect_after"]), "'aspect_after'"
    yield "wrong type", good.set_column(1, "step", pa.array(steps, pa.int32())), "column 'step'"
    yield "gap in step", _with(good, "step", 7, 8), "row 7: column 'step'"
    yield "unknown action", _with(good, "action", 3, "PUSH"), "row 3: column 'action'"
    yield "nan rho", _with(good, "rho", 5, [math.nan]), "row 5: column 'rho'"
    yield "inf rho", _with(good, "rho", 6, [0.1, math.inf, 0.0]), "row 6: column 'rho'"
    yield "rho length", _with(good, "rho", 2, [0.1, 0.2]), "row 2: column 'rho'"
    yield "null aspect", _with(good, "aspect_before", 4, None), "row 4: column 'aspect_before'"
    yield "mixed run", _with(good, "run_id", 9, "other"), "row 9: column 'run_id'"
    yield "no rows", good.slice(0, 0), "no rows"


@pytest.mark.parametrize("case", list(_bad_tables()), ids=lambda c: c[0])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, case):
    _, table, needle = case
    run_dir = tmp_path / "run"
    (run_dir / "experiences").mkdir(parents=True)
    pq.write_table(table, run_dir / "experiences" / "part-00000.parquet")  # bypass the cast
    assert main(["replay", str(run_dir), "--reward", "diffvar"]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1
    assert _outputs(run_dir) == {}


def test_missing_table_and_unknown_reward_exit_2(tmp_path, capsys):
    assert main(["replay", str(tmp_path), "--reward", "diffvar"]) == 2
    assert "experiences" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["replay", str(tmp_path), "--reward", "curiosity"])
    assert exc.value.code == 2


def test_config_comes_from_manifest_and_bad_config_exits_2(tmp_path, capsys, run_manifest):
    config = LearnerConfig(alpha=0.2, gamma=0.9)
    run_dir = _run_dir(tmp_path, _log(config=config))
    run_manifest(run_dir, extra={"learner": to_dict(config)})
    assert main(["replay", str(run_dir), "--reward", "diffvar", "--check"]) == 0
    run_manifest(run_dir, extra={"learner": {"alpha": 7}})
    (run_dir / "atg").rename(tmp_path / "old-atg")
    assert main(["replay", str(run_dir), "--reward", "infogain"]) == 2
    assert "alpha" in capsys.readouterr().err
    assert not (run_dir / "atg").exists()
    assert not (run_dir / "values" / "part-00002.parquet").exists()  # infogain's part


def test_a_manifest_naming_fixed_parameters_replays_at_their_value_only(
    tmp_path, capsys, run_manifest
):
    # A run's manifest may name parameters the learner fixes (learn._config.FIXED).
    run_dir = _run_dir(tmp_path, _log())
    stored = to_dict(LearnerConfig()) | {"lookahead": 1.0, "discovery_batch": 32, "p_refine": 0.2}
    run_manifest(run_dir, extra={"learner": stored})
    assert main(["replay", str(run_dir), "--reward", "diffvar", "--check"]) == 0
    run_manifest(run_dir, extra={"learner": stored | {"discovery_batch": 0}})
    assert main(["replay", str(run_dir), "--reward", "novelty"]) == 2
    assert "'discovery_batch' = 0: the learner only runs 32" in capsys.readouterr().err


def test_module_entry_point(tmp_path):
    run_dir = _run_dir(tmp_path, _log(steps=10, actions=("ORBIT",)))
    ok = subprocess.run(
        [sys.executable, "-m", "learn", "replay", str(run_dir), "--reward", "diffvar"],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    assert ok.returncode == 0, ok.stderr
    bad = subprocess.run(
        [sys.executable, "-m", "learn", "replay", str(tmp_path / "nope"), "--reward", "diffvar"],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1


def test_experiences_schema_is_the_contract():
    assert _log(steps=3).schema.equals(EXPERIENCES)
