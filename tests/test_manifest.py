"""The run manifest's one reader and writer (atglab.manifest): round trip, format, field errors."""

import importlib
import json
from pathlib import Path

import pytest

from atglab.errors import AtgError
from atglab.manifest import MANIFEST, Manifest, ManifestError, read_manifest, write_manifest
from collect.logbook import RunDir


def _manifest() -> Manifest:
    return Manifest(
        run_id="run-7",
        seed=7,
        policy="imsl",
        reward="diffvar",
        actions=["ORBIT", "GRASP"],
        steps=40,
        commit_every=8,
        recording=False,
        config={"world": {"object": "ARcube"}},
        code_version="0.1.0+test",
        schema_version="1",
        mujoco_version="3.0.0",
        status="complete",
        steps_committed=16,
        segments=2,
        extra={"learner": {"alpha": 0.5}},
    )


def test_a_manifest_round_trips_in_the_collectors_format(tmp_path: Path) -> None:
    manifest = _manifest()
    write_manifest(tmp_path, manifest)
    assert read_manifest(tmp_path) == manifest
    assert RunDir(tmp_path).read_manifest() == manifest  # the collector reads it the same way
    # The on-disk format existing runs have: sorted keys, two-space indent, a final newline.
    text = (tmp_path / MANIFEST).read_text()
    assert text == json.dumps(manifest.__dict__, indent=2, sort_keys=True) + "\n"
    assert list(json.loads(text)) == sorted(manifest.__dict__)
    assert not list(tmp_path.glob("*.tmp*"))  # written under a temporary name, renamed


def _write(folder: Path, change) -> Path:
    data = json.loads(_manifest().to_json())
    change(data)
    folder.mkdir()
    (folder / MANIFEST).write_text(json.dumps(data))
    return folder


@pytest.mark.parametrize(
    "change, needle",
    [
        (lambda d: d.update(segments="2"), "field 'segments' has the wrong type: '2'"),
        (lambda d: d.update(recording=1), "field 'recording' has the wrong type"),
        (lambda d: d.update(actions=["ORBIT", 3]), "field 'actions' has the wrong type"),
        (lambda d: d.pop("seed"), "field 'seed' is missing"),
        (lambda d: d.update(colour="red"), "unknown field 'colour'"),
        (lambda d: d.update(steps_committed=-1), "field 'steps_committed' is negative"),
    ],
)
def test_a_bad_field_is_one_line_naming_the_file_and_field(tmp_path, change, needle) -> None:
    run = _write(tmp_path / "run", change)
    with pytest.raises(ManifestError) as info:
        read_manifest(run)
    message = str(info.value)
    assert isinstance(info.value, AtgError) and "\n" not in message
    assert message.startswith(f"{run / MANIFEST}: ") and needle in message, message


def test_bad_json_and_no_file_are_one_line_naming_the_file(tmp_path: Path) -> None:
    with pytest.raises(ManifestError, match="no manifest") as info:
        read_manifest(tmp_path)
    assert str(tmp_path / MANIFEST) in str(info.value)
    (tmp_path / MANIFEST).write_text('{"seed": ')
    with pytest.raises(ManifestError, match="not a valid manifest") as info:
        read_manifest(tmp_path)
    assert "\n" not in str(info.value) and str(tmp_path / MANIFEST) in str(info.value)
    (tmp_path / MANIFEST).write_text("[1, 2]")
    with pytest.raises(ManifestError, match="expected a JSON object"):
        read_manifest(tmp_path)


@pytest.mark.parametrize(
    "module, args",
    [("learn", ["replay", "{run}", "--reward", "diffvar"]), ("transform", ["{run}"])],
)
def test_a_reader_exits_2_with_one_line_naming_the_field(tmp_path, module, args, capsys) -> None:
    run = _write(tmp_path / "run", lambda d: d.update(segments="2"))
    main = importlib.import_module(f"{module}.__main__").main
    assert main([a.format(run=run) for a in args]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "field 'segments' has the wrong type" in lines[0], lines
    assert str(run / MANIFEST) in lines[0]


def test_a_manifest_is_frozen_and_a_commit_returns_the_counted_one(tmp_path: Path) -> None:
    import dataclasses

    from atglab.schemas import TABLES

    manifest = _manifest()
    with pytest.raises(dataclasses.FrozenInstanceError):
        manifest.status = "running"  # type: ignore[misc]
    run = RunDir(tmp_path)
    experiences = TABLES["experiences"].empty_table()  # the row counts: the collector's tests
    committed = run.commit(manifest, 2, {"experiences": experiences}, {"seed": 7}, {})
    assert (committed.segments, committed.steps_committed, committed.status) == (3, 16, "complete")
    assert (manifest.segments, manifest.steps_committed) == (2, 16)  # the old one is unchanged
    assert read_manifest(tmp_path) == committed  # written last
