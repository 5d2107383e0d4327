"""Inputs that passed validation and then hung or crashed: each now ends in one line and exit 2,
with nothing already written changed.

Config values out of any usable range (a control period of 1e8 physics steps, batches of 2**40
points, a subnormal prior width, kilometres of depth noise, a tag of 1e-300 m), files that are no
config (/dev/zero), a manifest with a 5000-digit integer, a damaged last checkpoint, and a run
folder whose name is not UTF-8. Real in-process collects on tiny runs.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from atglab.parts import read_table
from collect.__main__ import main


def _digest(folder: Path) -> dict[str, str]:
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _one_line(capsys, needle: str) -> None:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("collect: error: "), err
    assert needle in err[0], err[0]


@pytest.fixture
def interrupted(tmp_path, tiny_collect) -> Path:
    """A copy of the reference run, its last segment uncommitted (as a kill leaves it)."""
    out = tmp_path / "runs" / "ref"
    shutil.copytree(tiny_collect.reference, out)
    manifest = json.loads((out / "manifest.json").read_text())
    manifest.update(segments=2, steps_committed=4, status="interrupted")
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return out


@pytest.mark.parametrize(
    ("toml", "field"),
    [
        ("[world.control]\ncontrol_period = 100000000\n", "world.control.control_period"),
        ("[learner]\nlhs_batch = 1099511627776\n", "learner"),
        ("[learner]\norbit_batch = 1099511627776\n", "learner"),
        ("[learner]\nprior_width = 5e-324\n", "learner.prior_width"),
        ("[world.noise]\ndepth_noise_a = 1e300\n", "world.noise.depth_noise_a"),
        ("[world.cube]\ntag_size = 1e-300\n", "world.cube.tag_size"),
        ("[world.control]\nbase_gain = 1e300\n", "world.control.base_gain"),
        ("seed_stream = 1\n", "seed_stream"),
        (f"commit_every = {'9' * 5000}\n", "not a usable config"),
    ],
)
def test_config_values_out_of_range_are_one_line(
    tmp_path, capsys, tiny_collect, toml, field
) -> None:
    config = tmp_path / "bad.toml"
    config.write_text(toml)
    out = tmp_path / "runs" / "new"
    assert main(tiny_collect.args(out, config=config)) == 2
    _one_line(capsys, field)
    assert not out.exists()


@pytest.mark.parametrize("flag", ["--config", "--catalogue"])
def test_a_device_is_no_config_file(tmp_path, capsys, tiny_collect, flag) -> None:
    out = tmp_path / "runs" / "new"
    args = tiny_collect.args(out)
    if flag == "--config":
        args[args.index("--config") + 1] = "/dev/zero"
    else:
        args += ["--catalogue", "/dev/zero"]
    assert main(args) == 2
    _one_line(capsys, "/dev/zero: not a regular file")
    assert not out.exists()


def test_a_huge_integer_in_the_manifest_is_one_line(interrupted, tiny_collect, capsys) -> None:
    manifest = (interrupted / "manifest.json").read_text()
    (interrupted / "manifest.json").write_text(
        manifest.replace('"seed": 5', '"seed": ' + "9" * 5000)
    )
    before = _digest(interrupted)
    assert main(tiny_collect.args(interrupted, "--resume")) == 2
    _one_line(capsys, "manifest.json: not a valid manifest")
    assert _digest(interrupted) == before


@pytest.mark.parametrize(
    "damage",
    [
        b"\xff\xfe not utf-8",
        b"{}",
        b"[]",
        b'{"seed": "five"}',
        "short mj_state",
        "NaN in mj_state",
        "wrong-length mj_state",
    ],
)
def test_a_damaged_last_checkpoint_is_one_line_and_changes_nothing(
    interrupted, tiny_collect, capsys, damage
) -> None:
    path = interrupted / "checkpoints" / "state-00001.json"
    state = json.loads(path.read_text())
    if damage == "short mj_state":
        state["mj_state"] = state["mj_state"][:0]
        data = json.dumps(state).encode()
    elif damage == "NaN in mj_state":
        state["mj_state"][3] = float("nan")
        data = json.dumps(state).encode()
    elif damage == "wrong-length mj_state":
        state["mj_state"] = state["mj_state"][:-5]
        data = json.dumps(state).encode()
    else:
        assert isinstance(damage, bytes)
        data = damage
    path.write_bytes(data)
    before = _digest(interrupted)
    assert main(tiny_collect.args(interrupted, "--resume")) == 2
    _one_line(capsys, "state-00001.json: ")
    assert _digest(interrupted) == before  # orphans and manifest as they were


def test_a_run_folder_name_that_is_not_utf8_is_one_line(tmp_path, tiny_collect, capsys) -> None:
    out = Path(os.fsdecode(os.fsencode(tmp_path) + b"/runs/bad\xffname"))
    assert main(tiny_collect.args(out)) == 2
    _one_line(capsys, "a run folder's path must be valid UTF-8")
    assert not (tmp_path / "runs").exists()


@pytest.fixture
def small_disk(tmp_path) -> Path:
    """A 400 KiB file system: the first segments fit, a later one does not."""
    mount = tmp_path / "disk"
    mount.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a small tmpfs needs root")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=400k", "tmpfs", str(mount)])
    if done.returncode != 0:
        pytest.skip("this machine does not mount tmpfs")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=True)


def test_a_full_disk_with_recordings_is_one_line_and_resumes(
    small_disk, tiny_collect, tmp_path
) -> None:
    """A full disk while a segment's recording is written ends in one line naming the file (no
    hang, no traceback, none of Rerun's log lines), and the run resumes elsewhere exactly."""
    out = small_disk / "run"
    args = [
        "--steps",
        "30",
        "--seed",
        "5",
        "--out",
        str(out),
        "--config",
        str(tiny_collect.config),
        "--quiet",
    ]
    done = subprocess.run(
        [sys.executable, "-m", "collect", *args], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0], done.stderr
    assert lines[0].startswith(f"collect: error: {small_disk}")
    moved = tmp_path / "moved" / "run"  # the same folder name: the same run id
    shutil.copytree(out, moved)
    whole = tmp_path / "whole" / "run"
    flags = ["--steps", "30", "--seed", "5", "--config", str(tiny_collect.config), "--quiet"]
    assert main([*flags, "--out", str(moved), "--resume"]) == 0
    assert main([*flags, "--out", str(whole)]) == 0
    for table in ("experiences", "frames", "wrenches", "poses"):
        assert read_table(moved, table).equals(read_table(whole, table))
