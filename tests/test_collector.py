"""The collector end to end on the real world: logs, determinism, crash safety, bad input."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from analyze.sql import query, refresh_views
from atglab.parts import list_parts, read_table
from atglab.processes import descendants, process_table
from atglab.seeding import make_rng
from collect.__main__ import main

REPO = Path(__file__).resolve().parents[1]
STEPS = 24


@pytest.fixture(scope="module")
def config_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("config") / "collect.toml"
    path.write_text("commit_every = 6\n")
    return path


def _args(out: Path, config: Path, *extra: str, steps: int = STEPS, seed: int = 5) -> list[str]:
    return [
        "--steps",
        str(steps),
        "--seed",
        str(seed),
        "--out",
        str(out),
        "--config",
        str(config),
        "--quiet",
        *extra,
    ]


def _start_after_first_commit(out: Path, config_file: Path, output: int) -> subprocess.Popen:
    """`python -m collect` into `out` in the background, returned once its first segment is
    committed (or after 120 s); its stdout and stderr go to `output` (PIPE: text)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "collect", *_args(out, config_file)],
        cwd=REPO,
        env=dict(os.environ, PYTHONHASHSEED="0"),
        stdout=output,
        stderr=output,
        text=True,
        start_new_session=True,  # its own process group, as a job in a terminal has
    )
    deadline = time.monotonic() + 120
    while not list_parts(out, "experiences") and time.monotonic() < deadline:
        time.sleep(0.02)
    return proc


def _run(args: list[str]) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONHASHSEED="0")
    return subprocess.run(
        [sys.executable, "-m", "collect", *args],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def _descendants(pid: int) -> set[int]:
    """Every live process below `pid`."""
    return {child for child, _ in descendants(pid, process_table())}


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(") ")[1][0] != "Z"
    except (OSError, IndexError):
        return False


def _experiences_bytes(run: Path) -> list[bytes]:
    return [p.read_bytes() for p in list_parts(run, "experiences")]


def _digest(folder: Path) -> dict[str, str]:
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def reference(tmp_path_factory, config_file) -> Path:
    """An uninterrupted run (with recordings) that the other tests compare against."""
    out = tmp_path_factory.mktemp("runs") / "runs" / "reference"
    assert main(_args(out, config_file)) == 0
    return out


def test_run_writes_every_raw_table_and_manifest(reference: Path) -> None:
    manifest = json.loads((reference / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["steps_committed"] == STEPS
    assert manifest["segments"] == STEPS // 6
    experiences = read_table(reference, "experiences")
    assert experiences.column("step").to_pylist() == list(range(STEPS))
    frames = read_table(reference, "frames")
    assert frames.column("step").to_pylist() == list(range(-1, STEPS))
    wrenches = read_table(reference, "wrenches").to_pylist()
    assert sum(row["observed"] for row in wrenches) == 2 * (STEPS + 1)
    assert len(read_table(reference, "poses")) == STEPS + 1
    meta = pq.read_metadata(list_parts(reference, "experiences")[0]).metadata
    assert {b"code_version", b"schema_version", b"mujoco_version"} <= set(meta)
    assert len(sorted(reference.glob("recording-*.rrd"))) == STEPS // 6


def test_recordings_load_with_the_rerun_reader(reference: Path) -> None:
    import rerun as rr

    reader = rr.chunk.RrdReader(reference / "recording-00000.rrd")
    recording = reader.recordings()[0]
    assert recording.recording_id == "reference"
    paths = {str(chunk.entity_path) for chunk in reader.stream()}
    assert any("camera" in p and "image" in p for p in paths), paths
    assert any("wrench" in p for p in paths), paths
    assert any("atg" in p for p in paths), paths


def _recorded_rows(run: Path, entity: str) -> list[dict]:
    import rerun as rr

    return [
        row
        for path in sorted(run.glob("recording-*.rrd"))
        for chunk in rr.chunk.RrdReader(path).stream()
        if chunk.entity_path == entity and not chunk.is_static
        # sim_time (nanoseconds) does not convert to timedelta exactly; no test reads it.
        for row in _without(chunk.to_record_batch(), "sim_time").to_pylist()
    ]


def _without(batch, column: str):
    names = batch.schema.names
    return batch.drop_columns([column]) if column in names else batch


def test_recording_sends_the_blueprint_once_per_run(reference: Path) -> None:
    import rerun as rr

    files = sorted(reference.glob("recording-*.rrd"))
    assert [len(rr.chunk.RrdReader(p).blueprints()) for p in files] == [1] + [0] * (len(files) - 1)


def test_recorded_graph_has_a_node_per_aspect_and_an_edge_per_transition(reference) -> None:
    experiences = read_table(reference, "experiences").to_pylist()
    graphs = {row["step"]: row for row in _recorded_rows(reference, "/atg")}
    assert sorted(graphs) == list(range(STEPS))  # after every step, not once per segment
    for step, graph in graphs.items():
        done = experiences[: step + 1]
        aspects = {e["aspect_before"] for e in done} | {e["aspect_after"] for e in done}
        transitions = {(e["aspect_before"], e["action"], e["aspect_after"]) for e in done}
        assert sorted(graph["GraphNodes:node_ids"]) == sorted(aspects)
        assert len(graph["GraphNodes:positions"]) == len(aspects)
        edges = [(e["first"], e["second"]) for e in graph["GraphEdges:edges"]]
        assert sorted(edges) == sorted((s, s2) for s, _, s2 in transitions)


def test_recorded_wrenches_name_units_and_sum_up_each_action(reference: Path) -> None:
    import rerun as rr

    first = rr.chunk.RrdReader(reference / "recording-00000.rrd")
    names = {
        c.entity_path: c.to_record_batch().column("SeriesLines:names").to_pylist()[0]
        for c in first.stream()
        if c.is_static and c.entity_path.startswith("/wrench/")
    }
    assert len(names) == 4
    for entity, series in names.items():
        unit = "(N)" if entity.endswith("force") else "(N·m)"
        assert all(name.endswith(unit) for name in series), (entity, series)
    steps = [r.get("step") for r in _recorded_rows(reference, "/wrench/left/force")]
    assert sorted(s for s in steps if s is not None) == list(range(STEPS))  # one each, no -1
    assert steps.count(None) > 2 * STEPS  # every sample, on sim_time alone


def test_same_seed_is_byte_identical_other_seed_differs(tmp_path, reference, config_file):
    again = tmp_path / "runs" / "reference"
    assert main(_args(again, config_file, "--no-recording")) == 0
    assert _experiences_bytes(again) == _experiences_bytes(reference)
    other = tmp_path / "runs" / "other"
    assert main(_args(other, config_file, "--no-recording", seed=6, steps=6)) == 0
    mine = read_table(reference, "experiences").drop_columns(["run_id"]).slice(0, 6)
    theirs = read_table(other, "experiences").drop_columns(["run_id"])
    assert not mine.equals(theirs)  # already within the first segment


def test_duckdb_views_answer_over_two_runs(tmp_path, config_file) -> None:
    runs = tmp_path / "runs"
    db = tmp_path / "atg.duckdb"
    assert main(_args(runs / "s1", config_file, "--no-recording", steps=6, seed=1)) == 0
    assert not db.exists()  # outside data/runs the collector creates no database of its own
    refresh_views(db, runs)
    assert main(_args(runs / "s2", config_file, "--no-recording", steps=6, seed=2)) == 0
    # ... but keeps one that is there up to date: s2 shows up without another refresh.
    table = query(
        "SELECT run_id, count(*) AS n FROM experiences GROUP BY run_id ORDER BY run_id", db
    )
    assert table.to_pylist() == [{"run_id": "s1", "n": 6}, {"run_id": "s2", "n": 6}]


# Two subprocess runs; the SIGINT test below keeps interruption in the default set.
@pytest.mark.slow
def test_sigkill_then_resume_equals_uninterrupted(tmp_path, reference, config_file) -> None:
    out = tmp_path / "runs" / "reference"
    proc = _start_after_first_commit(out, config_file, subprocess.DEVNULL)
    # Then kill at a seeded random moment within the next segments.
    time.sleep(float(make_rng(2024).uniform(0.0, 1.0)))
    helpers = _descendants(proc.pid)  # the recording writer
    assert helpers, "the run should have a recording writer process"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    # Nothing of the killed run lives on to write into the folder --resume is about to use.
    deadline = time.monotonic() + 30
    while any(_alive(p) for p in helpers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [p for p in helpers if _alive(p)]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "running"
    assert manifest["steps_committed"] < STEPS, "the kill came too late to test anything"
    for table in ("experiences", "frames", "wrenches", "poses"):
        for part in list_parts(out, table):
            pq.read_table(part)  # every part in place is whole
    done = _run(_args(out, config_file, "--resume"))
    assert done.returncode == 0, done.stderr
    assert read_table(out, "experiences").equals(read_table(reference, "experiences"))
    assert read_table(out, "frames").equals(read_table(reference, "frames"))


def test_sigint_commits_and_marks_interrupted(tmp_path, reference, config_file) -> None:
    out = tmp_path / "runs" / "reference"
    proc = _start_after_first_commit(out, config_file, subprocess.PIPE)
    # Ctrl-C in a terminal: the whole process group gets it, the recording writer included,
    # which must live on to write the segment the collector commits on its way out.
    os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "--resume" in stderr
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "interrupted"
    committed = read_table(out, "experiences")
    assert committed.num_rows == manifest["steps_committed"] < STEPS
    recordings = sorted(p.name for p in out.glob("recording-*.rrd"))
    assert recordings == [f"recording-{i:05d}.rrd" for i in range(manifest["segments"])]
    done = _run(_args(out, config_file, "--resume"))
    assert done.returncode == 0, done.stderr
    assert read_table(out, "experiences").equals(read_table(reference, "experiences"))


@pytest.mark.slow
def test_killed_recording_writer_stops_the_run_cleanly(tmp_path, reference, config_file) -> None:
    out = tmp_path / "runs" / "reference"
    proc = _start_after_first_commit(out, config_file, subprocess.PIPE)
    writers = [
        p
        for p in _descendants(proc.pid)
        if b"collect.recorder" in Path(f"/proc/{p}/cmdline").read_bytes()
    ]
    assert len(writers) == 1
    os.kill(writers[0], signal.SIGKILL)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 2, stderr
    assert "Traceback" not in stderr
    assert "recording writer process" in stderr and len(stderr.strip().splitlines()) == 1
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "interrupted" and manifest["steps_committed"] < STEPS
    done = _run(_args(out, config_file, "--resume"))
    assert done.returncode == 0, done.stderr
    assert read_table(out, "experiences").equals(read_table(reference, "experiences"))
    assert len(list(out.glob("recording-*.rrd"))) == len(list(reference.glob("recording-*.rrd")))


# The bad-input tests call the CLI's main() in this process (a subprocess costs ~2 s of imports
# each); test_bad_flags_exit_2_from_the_command_line keeps the real entry point covered.
def _main_exit(args: list[str], capsys) -> tuple[int, str]:
    try:
        code = main(args)
    except SystemExit as exc:  # argparse reports bad flags by exiting
        code = exc.code
    return code, capsys.readouterr().err


def test_refuses_to_overwrite_and_mismatched_resume(tmp_path, reference, config_file, capsys):
    before = _digest(reference)
    code, err = _main_exit(_args(reference, config_file), capsys)
    assert code == 2 and "--resume" in err
    other_config = tmp_path / "other.toml"
    other_config.write_text("commit_every = 6\n[world.noise]\npixel_noise = 3.0\n")
    code, err = _main_exit(_args(reference, other_config, "--resume"), capsys)
    assert code == 2
    assert "config.world.noise.pixel_noise" in err
    assert len(err.strip().splitlines()) == 1
    assert _digest(reference) == before


def test_bad_flags_exit_2_from_the_command_line(tmp_path) -> None:
    result = _run(["--steps", "0", "--out", str(tmp_path / "x")])
    assert result.returncode == 2
    assert "--steps" in result.stderr
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize(
    "flags, needle",
    [
        (["--steps", "0"], "--steps"),
        (["--steps", "abc"], "--steps"),
        (["--policy", "clever"], "--policy"),
        (["--actions", "jump"], "--actions"),
        (["--seed", "-3"], "--seed"),
    ],
)
def test_bad_flags_exit_2(tmp_path, flags, needle, capsys) -> None:
    code, err = _main_exit([*flags, "--out", str(tmp_path / "x")], capsys)
    assert code == 2
    assert needle in err
    assert not (tmp_path / "x").exists()


def test_bad_config_file_exit_2(tmp_path, capsys) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[world.noise]\npixel_nois = 3.0\n")
    code, err = _main_exit(
        ["--steps", "2", "--out", str(tmp_path / "x"), "--config", str(bad)], capsys
    )
    assert code == 2
    assert "world.noise.pixel_nois" in err and str(bad) in err
    assert not (tmp_path / "x").exists()


def test_corrupt_part_on_resume_exit_2_and_nothing_changes(tmp_path, config_file, capsys) -> None:
    out = tmp_path / "runs" / "r"
    assert main(_args(out, config_file, "--no-recording", steps=12)) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    manifest["status"] = "interrupted"
    (out / "manifest.json").write_text(json.dumps(manifest))
    part = list_parts(out, "frames")[1]
    part.write_bytes(part.read_bytes()[: part.stat().st_size // 2])  # truncated
    before = _digest(out)
    capsys.readouterr()
    code, err = _main_exit(_args(out, config_file, "--no-recording", "--resume", steps=12), capsys)
    assert code == 2
    assert "part-00001.parquet" in err
    assert len(err.strip().splitlines()) == 1
    assert _digest(out) == before
