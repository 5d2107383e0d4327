"""The object catalogue: validation on load, the scene it builds, bad input, the runs view."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from analyze.sql import query, refresh_views
from atglab.objects import (
    DEFAULT_OBJECT,
    CatalogueError,
    get_object,
    load_catalogue,
    object_names,
    parse_catalogue,
)
from collect.__main__ import main as collect_main
from collect.config import WorldConfig
from collect.scene import build_model

GOOD = """
[A]
size = [0.29, 0.29, 0.29]
mass = 1.0
friction = 0.8
tags = { "+x" = 0, "-x" = 2, "+z" = 4 }
"""


def test_the_shipped_catalogue_has_five_hard_objects() -> None:
    names = object_names()
    assert len(names) >= 5 and names[0] == DEFAULT_OBJECT
    cube = get_object("ARcube")
    assert cube.size == (0.29, 0.29, 0.29) and cube.mass == 1.0 and cube.friction == 0.8
    assert cube.tag_normals()[1] == (0.0, 1.0, 0.0)
    mirror = get_object("ARcube-mirror")
    # The look-alike: the same ids on the same top/bottom and +-x faces, +-y swapped.
    assert sorted(t for _, t in mirror.tags) == sorted(t for _, t in cube.tags)
    assert mirror.tags != cube.tags
    assert len(get_object("ARcube-sparse").tags) < len(cube.tags)
    assert get_object("ARbox").tags == cube.tags and get_object("ARbox").size != cube.size


def test_parse_gives_frozen_specs_in_face_order() -> None:
    spec = parse_catalogue(GOOD, "mem")["A"]
    assert spec.tags == (("+x", 0), ("-x", 2), ("+z", 4))
    with pytest.raises(AttributeError):
        spec.mass = 2.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda t: t.replace('"-x" = 2', '"-x" = 0'), "tag id 0 is used twice"),
        (lambda t: t.replace("[0.29, 0.29, 0.29]", "[0.29, -0.29, 0.29]"), "size[1]"),
        (lambda t: t.replace("[0.29, 0.29, 0.29]", "[0.29, 0.29]"), "size must be 3"),
        (lambda t: t.replace("[0.29, 0.29, 0.29]", "[0.29, 0.29, 5.0]"), "size[2]"),
        (lambda t: t.replace("mass = 1.0", "mass = 0.0"), "mass"),
        (lambda t: t.replace('"+z" = 4', '"top" = 4'), "unknown face 'top'"),
        (lambda t: t.replace('"+z" = 4', '"+z" = 9999'), "tags.+z"),
        (lambda t: t.replace("friction = 0.8", "friction = 0.8\ncolour = 1"), "unknown field"),
        (lambda t: t.replace("mass = 1.0\n", ""), "missing field 'mass'"),
    ],
)
def test_bad_entries_name_the_object_and_field(edit, needle) -> None:
    with pytest.raises(CatalogueError, match="object 'A'") as info:
        parse_catalogue(edit(GOOD), "mem")
    assert needle in str(info.value)


def test_unknown_name_lists_the_catalogue() -> None:
    with pytest.raises(CatalogueError, match="unknown object 'nope'.*ARcube"):
        get_object("nope")
    with pytest.raises(ValueError, match="unknown object"):
        WorldConfig(object="nope")


def test_every_object_builds_with_its_extents_and_tags() -> None:
    for name in object_names():
        spec = get_object(name)
        model = build_model(WorldConfig(object=name), spec)
        geom = model.geom("cube")
        np.testing.assert_allclose(geom.size, spec.half)
        assert model.body("cube").mass[0] == pytest.approx(spec.mass)
        for tag_id, normal in spec.tag_normals().items():
            pos = model.geom(f"tag{tag_id}").pos
            np.testing.assert_allclose(pos, np.asarray(normal) * (np.asarray(spec.half) + 5e-4))
        tagged = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) for i in range(model.ngeom)}
        assert {n for n in tagged if n and n.startswith("tag")} == {f"tag{t}" for _, t in spec.tags}


@pytest.mark.parametrize(
    ("catalogue", "name", "needle"),
    [
        (None, "nope", "unknown object 'nope'"),
        (GOOD.replace('"-x" = 2', '"-x" = 0'), "A", "tag id 0 is used twice"),
        (GOOD.replace("[0.29, 0.29, 0.29]", "[0.29, 0.0, 0.29]"), "A", "size[1]"),
    ],
)
def test_collect_catalogue_errors_exit_2_one_line_nothing_written(
    tmp_path, capsys, catalogue, name, needle
) -> None:
    args = ["--object", name, "--out", str(tmp_path / "runs" / "r")]
    if catalogue is not None:
        path = tmp_path / "objects.toml"
        path.write_text(catalogue)
        args += ["--catalogue", str(path)]
    assert collect_main(["--steps", "1", "--quiet", "--no-recording", *args]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], lines
    assert not (tmp_path / "runs").exists()


def test_runs_view_gives_the_object_per_run(tmp_path) -> None:
    runs = tmp_path / "runs"
    for run_id, world in (("old", {}), ("new", {"object": "ARbox"})):
        (runs / run_id).mkdir(parents=True)
        manifest = {"run_id": run_id, "seed": 1, "config": {"world": world}, "status": "complete"}
        (runs / run_id / "manifest.json").write_text(json.dumps(manifest))
    db = tmp_path / "atg.duckdb"
    assert "runs" in refresh_views(db, runs)
    rows = query("SELECT run_id, object FROM runs ORDER BY run_id", db).to_pylist()
    # A manifest from before the catalogue recorded no object: it was the ARcube.
    assert rows == [{"run_id": "new", "object": "ARbox"}, {"run_id": "old", "object": "ARcube"}]


def test_load_catalogue_unreadable_file_is_one_line(tmp_path) -> None:
    with pytest.raises(CatalogueError, match="cannot read"):
        load_catalogue(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[A\n")
    with pytest.raises(CatalogueError, match="not valid TOML"):
        load_catalogue(bad)
