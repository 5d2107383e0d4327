"""`python -m transform RUN_DIR`: offline tables equal online ones; bad input fails cleanly."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pytest

from atglab.config_io import to_dict
from atglab.frames import clean_images, perceived_images
from atglab.images import encode_depth_png
from atglab.parts import list_parts, read_table, write_part
from collect.config import WorldConfig
from collect.world import World
from lab.aspect_survey import head_on_theta
from transform import (
    GraspThresholds,
    PerceptionConfig,
    derive_tables,
    frame_from_observation,
    percept_tables,
    run_perception_config,
)
from transform.__main__ import main


@pytest.fixture(scope="module")
def run(tmp_path_factory, record_run):
    """A short real run, noise on: a head-on view, a valid grasp, release, a failed grasp and
    two orbits -- frames and wrenches (with samples during the grasps) in two parts each."""
    world = World(WorldConfig(), seed=21)
    script = [
        lambda obs: ("ORBIT", (head_on_theta(obs, 2),)),
        ("GRASP", (0.0, 0.0, 0.0)),
        ("RELEASE", ()),
        ("GRASP", (0.0, 0.0, 0.19)),
        ("ORBIT", (math.radians(40.0),)),
        ("ORBIT", (math.radians(-100.0),)),
    ]
    recorded = record_run(tmp_path_factory.mktemp("runs") / "run-a", world, script)
    world.close()
    return recorded


def _derive_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_the_recorded_run_covers_what_perception_must_handle(run):
    aspects = [p.aspect for p in run.percepts]
    assert aspects[1] == "ARtag:2 ARtag:4"
    assert aspects[2] == aspects[1] + " | grasp"
    assert "grasp" not in aspects[3] + aspects[4]
    wrenches = read_table(run.run_dir, "wrenches")
    assert not all(wrenches.column("observed").to_pylist())  # samples during actions too
    assert len(list_parts(run.run_dir, "frames")) == 2


def test_a_frames_query_gives_back_the_image_perception_used(run):
    """SQL over the frames parts + atglab.frames.perceived_images: the online input, bit for bit."""
    import duckdb

    rows = (
        duckdb.sql(f"SELECT * FROM read_parquet('{run.run_dir}/frames/*.parquet') ORDER BY step")
        .to_arrow_table()
        .to_pylist()
    )
    assert [r["step"] for r in rows] == list(range(-1, 6))
    for row, obs in zip(rows, run.observations, strict=True):
        online = frame_from_observation(obs, row["step"])  # what perception observed
        rgb, depth_mm = perceived_images(row)
        assert np.array_equal(rgb, online.rgb) and np.array_equal(depth_mm, online.depth_mm)
        clean_rgb, clean_depth = clean_images(row)  # the stored render is the noise-free one
        assert np.array_equal(clean_rgb, obs.rgb_clean)
        assert np.array_equal(clean_depth, obs.depth_clean_mm)
        assert not np.array_equal(clean_rgb, rgb) and not np.array_equal(clean_depth, depth_mm)


def test_offline_derivation_equals_online_perception(run, tmp_path, capsys):
    code, out, err = _derive_cli([run.run_dir, "--out", tmp_path], capsys)
    assert code == 0 and err == "" and "6 actions (7 observations, " in out
    online = percept_tables(run.percepts, run.run_id)
    for name in ("features", "aspects"):
        offline = read_table(tmp_path, name)
        assert offline.equals(online[name]), name
    aspects = read_table(tmp_path, "aspects")
    assert aspects.column("step").to_pylist() == list(range(-1, 6))
    features = read_table(tmp_path, "features")
    grasp = features.filter(pc.equal(features.column("type"), "grasp"))
    assert grasp.column("step").to_pylist() == [1]
    assert grasp.column("u").to_pylist() == [None]
    assert all(len(s) == 9 for s in features.column("sigma").to_pylist())


def test_cli_writes_into_the_run_and_refuses_to_overwrite(run, tmp_path, capsys):
    run_dir = tmp_path / "run"
    shutil.copytree(run.run_dir, run_dir)
    cmd = [sys.executable, "-m", "transform", str(run_dir)]
    first = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert first.returncode == 0, first.stderr
    again = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert again.returncode == 2
    assert again.stderr.count("\n") == 1 and "already has parts" in again.stderr
    stale = write_part(run_dir, "aspects", 1, read_table(run_dir, "aspects"))
    code, _, err = _derive_cli([run_dir, "--force"], capsys)
    assert code == 0, err
    assert not stale.exists()  # --force replaces the table, it does not add to it
    assert read_table(run_dir, "aspects").equals(
        percept_tables(run.percepts, run.run_id)["aspects"]
    )


def _replace_table(run_dir: Path, name: str, table: pa.Table) -> None:
    for part in list_parts(run_dir, name):
        part.unlink()
    write_part(run_dir, name, 0, table)


def _set_cell(table: pa.Table, column: str, row: int, value) -> pa.Table:
    values = table.column(column).to_pylist()
    values[row] = value
    field = table.schema.field(column)
    return table.set_column(table.column_names.index(column), field, pa.array(values, field.type))


def _row_of_step(table: pa.Table, step: int, **match) -> int:
    steps = table.column("step").to_pylist()
    for i, s in enumerate(steps):
        if s == step and all(table.column(k)[i].as_py() == v for k, v in match.items()):
            return i
    raise AssertionError(f"no row for step {step} {match}")


def _bad_frames(table: pa.Table) -> pa.Table:
    return _set_cell(table, "rgb_png", _row_of_step(table, 2), b"\x89PNG\r\n\x1a\nnot really")


def _small_depth(table: pa.Table) -> pa.Table:
    small = encode_depth_png(np.full((240, 320), 1000, np.uint16))
    return _set_cell(table, "depth_png", _row_of_step(table, 1), small)


def _duplicate_frame(table: pa.Table) -> pa.Table:
    return pa.concat_tables([table, table.slice(_row_of_step(table, 3), 1)])


def _nan_wrench(table: pa.Table) -> pa.Table:
    return _set_cell(table, "fx", _row_of_step(table, 0, hand="right", observed=True), float("nan"))


@pytest.mark.parametrize(
    ("table", "damage", "message"),
    [
        ("frames", _bad_frames, "frames step 2: rgb PNG is not decodable"),
        ("frames", _small_depth, "frames step 1: depth PNG is 320x240, expected 640x480"),
        ("frames", _duplicate_frame, "frames step 3: two frames at sim_time"),
        ("wrenches", _nan_wrench, "wrenches step 0 (right): fx is nan"),
        ("frames", None, "frames: "),
        ("wrenches", None, "wrenches: "),
    ],
    ids=[
        "undecodable-rgb",
        "depth-wrong-size",
        "duplicate-frame",
        "wrench-nan",
        "no-frames",
        "no-wrenches",
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(
    run, tmp_path, capsys, table, damage, message
):
    run_dir = tmp_path / "run"
    shutil.copytree(run.run_dir, run_dir)
    if damage is None:
        shutil.rmtree(run_dir / table)
    else:
        _replace_table(run_dir, table, damage(read_table(run_dir, table)))
    code, out, err = _derive_cli([run_dir], capsys)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and message in err, err
    assert not (run_dir / "features").exists() and not (run_dir / "aspects").exists()


def test_frames_taken_during_an_action_are_not_the_steps_observation(run, tmp_path):
    """Only a step's latest frame is perceived: an earlier one (even unreadable) is ignored."""
    run_dir = tmp_path / "run"
    shutil.copytree(run.run_dir, run_dir)
    frames = read_table(run_dir, "frames")
    row = _row_of_step(frames, 2)
    earlier = frames.slice(row, 1)
    earlier = _set_cell(earlier, "sim_time", 0, earlier.column("sim_time")[0].as_py() - 0.05)
    earlier = _set_cell(earlier, "rgb_png", 0, b"during the grasp")
    _replace_table(run_dir, "frames", pa.concat_tables([frames, earlier]))
    online = percept_tables(run.percepts, run.run_id)
    offline = derive_tables(run_dir)
    assert all(offline[name].equals(online[name]) for name in online)


def test_derive_tables_is_deterministic(run):
    first, second = derive_tables(run.run_dir), derive_tables(run.run_dir)
    for name in first:
        assert first[name].equals(second[name])


def test_the_perception_config_comes_from_the_manifest(run, tmp_path, capsys, run_manifest):
    run_dir = tmp_path / "run"
    shutil.copytree(run.run_dir, run_dir)
    assert run_perception_config(run_dir) == PerceptionConfig()  # no manifest: defaults
    recorded = PerceptionConfig(moved_distance=0.05, grasp=GraspThresholds(min_compression=4.0))
    run_manifest(run_dir, extra={"perception": to_dict(recorded)})
    assert run_perception_config(run_dir) == recorded
    run_manifest(run_dir, extra={"perception": {"sweep_slop": 2.0}})
    code, _, err = _derive_cli([run_dir], capsys)
    assert code == 2 and "manifest.json: field 'extra.perception' is unusable" in err
    assert "sweep_slop" in err and err.count("\n") == 1
