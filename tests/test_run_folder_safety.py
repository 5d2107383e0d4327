"""What a collector deletes: only its own files, inside the run, never through a symlink.

Each case is a way a run folder was seen to lose a user's files: a derived table folder that is a
symlink out of the run, `--force` pointed at a folder that is not a run, a user's
`part-00007.parquet.bak` beside the parts, and a first commit killed before its manifest's rename.
Real in-process collects on tiny runs (6 actions, 160x120 camera, no recordings).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from atglab.parts import list_parts, read_table
from atglab.views import refresh_views
from collect.__main__ import main


@pytest.fixture
def run(tmp_path, tiny_collect) -> Path:
    out = tmp_path / "runs" / "ref"
    shutil.copytree(tiny_collect.reference, out)
    return out


def _uncommit(run: Path, keep: int) -> None:
    manifest = json.loads((run / "manifest.json").read_text())
    rows = sum(pq.read_metadata(p).num_rows for p in list_parts(run, "experiences")[:keep])
    manifest.update(segments=keep, steps_committed=rows, status="interrupted")
    (run / "manifest.json").write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")


def _precious(tmp_path: Path) -> Path:
    """A folder of a user's files outside every run."""
    folder = tmp_path / "precious"
    (folder / "sub").mkdir(parents=True)
    (folder / "notes.txt").write_text("keep me")
    (folder / "sub" / "part-00000.parquet").write_text("not a run's part")
    (folder / "values.json").write_text("{}")
    return folder


def _files(folder: Path) -> list[str]:
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


@pytest.mark.parametrize("derived", ["atg", "features", "values"])
def test_resume_never_deletes_through_a_symlinked_derived_folder(
    tmp_path, run, tiny_collect, derived
) -> None:
    precious = _precious(tmp_path)
    before = _files(precious)
    _uncommit(run, 1)
    shutil.rmtree(run / derived, ignore_errors=True)
    (run / derived).symlink_to(precious, target_is_directory=True)
    assert main(tiny_collect.args(run, "--resume")) == 0
    assert _files(precious) == before  # nothing outside the run was touched
    assert not (run / derived).exists()  # the link itself, a stale derived table, is gone
    assert read_table(run, "experiences").equals(read_table(tiny_collect.reference, "experiences"))


def test_resume_keeps_a_users_files_beside_the_parts(run, tiny_collect) -> None:
    _uncommit(run, 1)
    backup = run / "experiences" / "part-00002.parquet.bak"
    shutil.copy(run / "experiences" / "part-00002.parquet", backup)
    notes = run / "notes.tmp"
    notes.write_text("mine")
    mine = run / "features" / "my-notes.md"
    mine.parent.mkdir(exist_ok=True)
    mine.write_text("mine too")
    assert main(tiny_collect.args(run, "--resume")) == 0
    assert backup.exists() and notes.read_text() == "mine" and mine.read_text() == "mine too"
    assert read_table(run, "experiences").equals(read_table(tiny_collect.reference, "experiences"))


def test_force_refuses_a_folder_that_is_not_a_run(tmp_path, tiny_collect, capsys) -> None:
    runs = tmp_path / "runs"
    shutil.copytree(tiny_collect.reference, runs / "a")
    shutil.copytree(tiny_collect.reference, runs / "b")
    (runs / "notes.txt").write_text("keep me")
    before = _files(runs)
    assert main(tiny_collect.args(runs, "--force")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"collect: error: {runs}: not a run folder (no manifest.json); --force replaces only a run"
    ]
    assert _files(runs) == before


def test_force_replaces_a_run_without_following_its_symlinks(tmp_path, run, tiny_collect) -> None:
    precious = _precious(tmp_path)
    before = _files(precious)
    (run / "link").symlink_to(precious, target_is_directory=True)
    (run / "experiences" / "link").symlink_to(precious, target_is_directory=True)
    assert main(tiny_collect.args(run, "--force")) == 0
    assert _files(precious) == before
    assert read_table(run, "experiences").equals(read_table(tiny_collect.reference, "experiences"))


@pytest.mark.parametrize("resume", [False, True])
def test_a_first_commit_killed_before_its_manifest_recovers(tmp_path, tiny_collect, resume) -> None:
    """A SIGKILL during the first manifest write leaves only `.manifest.json.tmp` (and perhaps
    parts of segment 0): a rerun, or --resume, starts the run over as if uninterrupted."""
    out = tmp_path / "runs" / "killed"
    out.mkdir(parents=True)
    (out / ".manifest.json.tmp").write_text('{"run_id": "kil')
    assert main(tiny_collect.args(out, *(["--resume"] if resume else []))) == 0
    assert not (out / ".manifest.json.tmp").exists()
    for table in ("experiences", "poses"):  # the same run, under another folder's run id
        got, want = (
            read_table(r, table).drop_columns(["run_id"]) for r in (out, tiny_collect.reference)
        )
        assert got.equals(want)


def _flip_a_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x10  # inside a data page: the footer still reads
    path.write_bytes(bytes(data))


def _double_the_rows(path: Path) -> None:
    table = pq.read_table(path)
    pq.write_table(pa.concat_tables([table, table]), path)  # a well-formed part, twice the rows


@pytest.mark.parametrize(
    ("table", "damage"), [("wrenches", _flip_a_byte), ("poses", _double_the_rows)]
)
def test_a_damaged_committed_part_is_caught_by_its_checksum(
    tmp_path, run, tiny_collect, capsys, table, damage
) -> None:
    _uncommit(run, 2)
    part = run / table / "part-00001.parquet"
    damage(part)
    before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    assert main(tiny_collect.args(run, "--resume")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(part) in err[0], err
    assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()} == before
    # the views leave the run out, with one warning naming the part
    messages: list[str] = []
    refresh_views(tmp_path / "atg.duckdb", run.parent, warn=messages.append)
    assert len(messages) == 1 and str(part) in messages[0]
