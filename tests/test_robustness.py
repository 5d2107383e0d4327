"""The collector under bad conditions: the run-folder lock, config checks before any write,
file-system errors, damaged folders on --resume, the commit point for readers, signals at start-up.

Real processes on tiny runs (6 actions, 160x120 camera, no recordings); nothing is mocked. Each
refusal is checked for exit code 2, one line naming the file or field, and an unchanged folder.
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import duckdb
import pyarrow.parquet as pq
import pytest

from atglab.parts import committed_parts, list_parts, read_table
from collect.__main__ import main
from collect.logbook import RunDir, RunError
from learn.__main__ import main as learn_main

REPO = Path(__file__).resolve().parents[1]
STEPS = 6
TINY = "commit_every = 2\n[world.camera]\nwidth = 160\nheight = 120\n"


def _env() -> dict[str, str]:
    path = os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH")) if p)
    return dict(os.environ, PYTHONHASHSEED="0", PYTHONPATH=path)


def _args(out: Path, config: Path, *extra: str, steps: int = STEPS) -> list[str]:
    return ["--steps", str(steps), "--seed", "5", "--out", str(out), "--config", str(config)] + [
        "--quiet",
        "--no-recording",
        *extra,
    ]


def _collect(*args: str, cwd: Path = REPO, limit_bytes: int | None = None):
    def limit() -> None:  # a file-size limit makes writes fail with EFBIG, like a full disk
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    return subprocess.run(
        [sys.executable, "-m", "collect", *args],
        cwd=cwd,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=300,
        preexec_fn=limit if limit_bytes else None,
    )


def _digest(folder: Path) -> dict[str, str]:
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _one_line_error(proc: subprocess.CompletedProcess, needle: str) -> None:
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert needle in lines[0], lines[0]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("config") / "tiny.toml"
    path.write_text(TINY)
    return path


@pytest.fixture(scope="module")
def reference(tmp_path_factory, tiny) -> Path:
    out = tmp_path_factory.mktemp("ref") / "runs" / "ref"
    assert main(_args(out, tiny)) == 0
    return out


@pytest.fixture
def run(tmp_path, reference) -> Path:
    """A fresh copy of the reference run, to damage."""
    out = tmp_path / "runs" / "ref"
    shutil.copytree(reference, out)
    return out


def _uncommit(run: Path, keep: int) -> None:
    """What a kill in the middle of commit `keep` leaves: its parts on disk, the manifest not."""
    manifest = json.loads((run / "manifest.json").read_text())
    rows = sum(pq.read_metadata(p).num_rows for p in list_parts(run, "experiences")[:keep])
    manifest.update(segments=keep, steps_committed=rows, status="running")
    (run / "manifest.json").write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")


# 2. A damaged run elsewhere in the tree never fails a collector whose run completed.


@pytest.mark.slow
def test_collector_completes_beside_a_damaged_run(tmp_path, reference, tiny) -> None:
    runs = tmp_path / "data" / "runs"
    bad = runs / "bad"
    shutil.copytree(reference, bad)
    part = bad / "frames" / "part-00001.parquet"
    part.write_bytes(part.read_bytes()[:100])
    before = _digest(bad)
    done = _collect(*_args(Path("data/runs/new"), tiny, steps=2), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    warning = done.stderr.strip().splitlines()
    assert len(warning) == 1 and "warning" in warning[0] and str(part) in warning[0], warning
    db = tmp_path / "data" / "atg.duckdb"
    assert duckdb.connect(str(db), read_only=True).sql(
        "SELECT DISTINCT run_id FROM experiences"
    ).fetchall() == [("new",)]
    assert _digest(bad) == before
    # Even a database that cannot be written only warns: the run itself is complete.
    db.unlink()
    db.mkdir()
    again = _collect(*_args(Path("data/runs/new2"), tiny, steps=2), cwd=tmp_path)
    assert again.returncode == 0 and "views not refreshed" in again.stderr, again.stderr


# 3. The lock.

_HOLDER = """
import sys, time
from collect.logbook import RunDir
with RunDir(sys.argv[1]).lock(create=True):
    print("locked", flush=True)
    time.sleep(600)
"""


def test_lock_refuses_while_held_and_dies_with_its_holder(tmp_path) -> None:
    folder = tmp_path / "run"
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLDER, str(folder)], env=_env(), stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(RunError, match="another collector"):
            with RunDir(folder).lock(create=False):
                pass
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    with RunDir(folder).lock(create=False):  # the kernel released it with the process
        pass
    assert list(folder.iterdir()) == []  # the lock wrote nothing into the run


@pytest.mark.slow
def test_second_writer_and_resume_against_a_live_run_are_refused(tmp_path, tiny, reference):
    out = tmp_path / "runs" / "live"
    writer = subprocess.Popen(
        [sys.executable, "-m", "collect", *_args(out, tiny, steps=400)],
        cwd=REPO,
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 120
        while not committed_parts(out, "experiences") and time.monotonic() < deadline:
            time.sleep(0.05)
        assert committed_parts(out, "experiences"), "the writer never committed"
        other = ["--steps", "4", "--seed", "6", "--out", str(out), "--config", str(tiny)]
        _one_line_error(_collect(*other, "--force", "--quiet"), "another collector")
        _one_line_error(_collect(*_args(out, tiny, "--resume", steps=400)), "another collector")
        assert writer.poll() is None  # the refusals did not disturb it
    finally:
        writer.send_signal(signal.SIGKILL)
        writer.wait()
    # Killed, it holds nothing: a resume takes the folder at once (to a short budget's end).
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["seed"] == 5 and manifest["status"] == "running"
    assert RunDir(out).verify(RunDir(out).read_manifest()) is not None


# 4. The whole config is checked before anything is written.


@pytest.mark.parametrize(
    "toml, field",
    [
        ('reward = "bogus"', "reward"),
        ("[world.control]\ntimestep = nan", "world.control.timestep"),
        ("[world.control]\ntimestep = -0.005", "world.control.timestep"),
        ("[world.camera]\nwidth = 0", "world.camera.width"),
        ("[world.camera]\nwidth = 100000", "world.camera.width"),
        ("[world.cube]\nsize = inf", "world.cube.size"),
        ("[world]\ngrasp_low = [0.2, -0.05, -0.08]", "world.grasp_low"),
        ("[world.noise]\npixel_noise = 1e308", "world.noise.pixel_noise"),
        ("[learner]\nepsilon = inf", "learner.epsilon"),
        ("commit_every = 0", "commit_every"),
    ],
)
def test_bad_config_value_is_one_line_and_writes_nothing(tmp_path, capsys, toml, field) -> None:
    config = tmp_path / "bad.toml"
    config.write_text(toml + "\n")
    out = tmp_path / "runs" / "r"
    assert main(["--steps", "2", "--out", str(out), "--config", str(config), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0] and str(config) in err[0], err
    assert not out.exists() and not (tmp_path / "atg.duckdb").exists()


def test_bad_config_against_an_existing_run_changes_nothing(tmp_path, run, capsys) -> None:
    before = _digest(run)
    folder = tmp_path / "a-folder.toml"
    folder.mkdir()
    assert main(_args(run, folder, "--force")) == 2
    assert str(folder) in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[world.control]\ntimestep = -0.005\n")
    assert main(_args(run, bad, "--force")) == 2
    assert _digest(run) == before


# 5. File-system errors.


@pytest.mark.slow
def test_out_naming_a_file_is_one_line(tmp_path, tiny) -> None:
    target = tmp_path / "a-file"
    target.write_text("x")
    _one_line_error(_collect(*_args(target, tiny)), str(target))
    assert target.read_text() == "x"


@pytest.mark.slow
def test_failed_write_is_one_line_leaves_no_tmp_and_resume_completes(tmp_path, tiny, reference):
    out = tmp_path / "runs" / "ref"  # the reference's run id
    # A file-size limit below one frames part: the first commit fails like a full disk would.
    failed = _collect(*_args(out, tiny), limit_bytes=20_000)
    assert failed.returncode == 2, failed.stderr
    assert len(failed.stderr.strip().splitlines()) == 1 and "Traceback" not in failed.stderr
    assert "File too large" in failed.stderr
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]
    done = _collect(*_args(out, tiny, "--resume"))
    assert done.returncode == 0, done.stderr
    assert read_table(out, "experiences").equals(read_table(reference, "experiences"))


@pytest.mark.slow
def test_derived_outputs_to_bad_places_are_one_line(tmp_path, run) -> None:
    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    a_dir = tmp_path / "a-dir"
    a_dir.mkdir()
    for command, needle in [
        (["transform", str(run), "--out", str(a_file)], str(a_file)),
        (["analyze", "compare", str(run), "--csv", str(a_dir)], str(a_dir)),
    ]:
        proc = subprocess.run(
            [sys.executable, "-m", *command],
            cwd=tmp_path,
            env=_env(),
            capture_output=True,
            text=True,
        )
        _one_line_error(proc, needle)
    assert a_file.read_text() == "x" and list(a_dir.iterdir()) == []
    assert not [p for p in tmp_path.rglob("*") if p.name.endswith(".tmp")]


@pytest.mark.slow
def test_learn_replay_write_failure_is_one_line(tmp_path, run) -> None:
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (100, 100))

    before = _digest(run)
    proc = subprocess.run(
        [sys.executable, "-m", "learn", "replay", str(run), "--reward", "diffvar"],
        env=_env(),
        capture_output=True,
        text=True,
        preexec_fn=limit,
    )
    _one_line_error(proc, "File too large")
    assert proc.stderr.startswith("learn replay: error: ")
    assert not [p for p in run.rglob("*") if p.name.endswith(".tmp")]
    after = _digest(run)
    assert {k: v for k, v in after.items() if k in before} == before


# 6. --resume on damaged folders.


@pytest.mark.slow
def test_resume_ignores_a_stray_file_and_rebuilds_the_run(tmp_path, run, tiny, reference) -> None:
    _uncommit(run, 1)
    stray = run / "experiences" / "part-old.parquet"
    shutil.copy(run / "experiences" / "part-00000.parquet", stray)
    done = _collect(*_args(run, tiny, "--resume"))
    assert done.returncode == 0, done.stderr
    assert read_table(run, "experiences").equals(read_table(reference, "experiences"))
    assert stray.exists()  # not a part of the run: left alone


def test_resume_refuses_a_manifest_field_of_the_wrong_type(run, tiny) -> None:
    manifest = json.loads((run / "manifest.json").read_text())
    manifest.update(segments="2", status="interrupted")
    (run / "manifest.json").write_text(json.dumps(manifest))
    before = _digest(run)
    assert main(_args(run, tiny, "--resume")) == 2
    assert _digest(run) == before


@pytest.mark.slow
def test_resume_refuses_a_manifest_field_of_the_wrong_type_one_line(run, tiny) -> None:
    manifest = json.loads((run / "manifest.json").read_text())
    manifest.update(segments="2", status="interrupted")
    (run / "manifest.json").write_text(json.dumps(manifest))
    _one_line_error(_collect(*_args(run, tiny, "--resume")), "'segments'")


def test_parts_written_by_duckdb_copy_read_back(run) -> None:
    # DuckDB's COPY marks every field NOT NULL; the contract compares types, not nullability.
    part = run / "experiences" / "part-00001.parquet"
    copy = part.with_name("copy.parquet")
    duckdb.sql(f"COPY (SELECT * FROM read_parquet('{part}')) TO '{copy}' (FORMAT parquet)")
    assert not pq.read_schema(copy).field("step").nullable
    original = read_table(run, "experiences")
    os.replace(copy, part)
    assert read_table(run, "experiences").equals(original)


# 9. Readers see committed segments only; --resume drops what was derived from an older state.


def test_readers_ignore_parts_past_the_commit_point(tmp_path, run) -> None:
    _uncommit(run, 2)  # parts of segment 2 stay on disk, as after a kill in mid-commit
    assert read_table(run, "experiences").num_rows == 4
    assert len(read_table(run, "frames").column("step").unique()) == 5  # steps -1 to 3
    assert learn_main(["replay", str(run), "--reward", "diffvar"]) == 0
    assert read_table(run, "values").num_rows == 4


@pytest.mark.slow
def test_resume_removes_stale_derived_tables(run, tiny, reference) -> None:
    _uncommit(run, 2)
    proc = subprocess.run(
        [sys.executable, "-m", "learn", "replay", str(run), "--reward", "diffvar"],
        env=_env(),
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0 and (run / "values").is_dir()
    done = _collect(*_args(run, tiny, "--resume"))
    assert done.returncode == 0, done.stderr
    assert not (run / "values").exists() and not (run / "atg").exists()
    assert read_table(run, "experiences").equals(read_table(reference, "experiences"))


# 10. Signals at start-up.


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_during_start_up_exits_130_in_one_line(tmp_path, tiny, sig) -> None:
    out = tmp_path / "runs" / "r"
    proc = subprocess.Popen(
        [sys.executable, "-m", "collect", *_args(out, tiny)],
        cwd=REPO,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # The folder appears when the collector takes its lock, before the world is built.
    deadline = time.monotonic() + 120
    while not out.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.005)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and len(stderr.strip().splitlines()) == 1, stderr
    manifest = out / "manifest.json"
    # Either nothing was written yet, or the run is marked interrupted: never left `running`.
    assert not manifest.exists() or json.loads(manifest.read_text())["status"] == "interrupted"


# 12. Small ones.


def test_absurd_step_budget_is_refused(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--steps", "100000000000000000000000", "--out", str(tmp_path / "r")])
    assert exit_.value.code == 2 and "--steps" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("out", ["/proc/atg-run", "FILE/run"])
def test_a_run_folder_that_cannot_be_created_is_named(tmp_path, tiny, capsys, out) -> None:
    (tmp_path / "FILE").write_text("a file, not a folder\n")
    out = out.replace("FILE", str(tmp_path / "FILE"))
    assert main(_args(Path(out), tiny, steps=1)) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"collect: error: {out}: the run folder cannot be created (")
    assert err.count("\n") == 1
