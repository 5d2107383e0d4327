"""The views are never stale: every command that writes a run's tables refreshes the database
beside its runs folder and says which one (or that none was), and names what comes next."""

from __future__ import annotations

import shutil
from pathlib import Path

import duckdb
import pytest

from collect.__main__ import main as collect_main
from learn.__main__ import main as learn_main
from transform.__main__ import main as transform_main

RAW_VIEWS = {"experiences", "frames", "poses", "runs", "wrenches"}


def _views(db: Path) -> set[str]:
    with duckdb.connect(str(db), read_only=True) as con:
        rows = con.sql("SELECT view_name FROM duckdb_views() WHERE NOT internal").fetchall()
    return {name for (name,) in rows}


def test_collect_transform_replay_each_refresh_the_views(
    tmp_path: Path, tiny_collect, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    monkeypatch.chdir(tmp_path)
    run, db = Path("data/runs/r"), Path("data/atg.duckdb")
    assert collect_main(tiny_collect.args(run)) == 0
    out = capsys.readouterr().out
    assert "complete: 6 actions in data/runs/r\n" in out
    assert "views refreshed in data/atg.duckdb" in out
    assert "python -m analyze score data/runs/r " in out
    assert "python -m analyze report data/runs/r " in out
    assert "rerun" not in out  # --no-recording: no .rrd to scrub
    assert _views(db) == RAW_VIEWS

    assert transform_main([str(run)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("transform: 6 actions (7 observations, ")
    assert "transform: views refreshed in data/atg.duckdb" in out
    assert _views(db) == RAW_VIEWS | {"aspects", "features"}

    assert learn_main(["replay", str(run), "--reward", "novelty"]) == 0
    out = capsys.readouterr().out
    first = out.splitlines()[0]
    assert first.startswith("learn replay: the ATG of data/runs/r with reward novelty: ")
    assert " aspects, " in first and " edges; wrote" in first
    assert "  data/runs/r/atg_edges/part-00001.parquet\n" in out
    assert "  data/runs/r/atg/novelty.json\n" in out
    assert "learn replay: views refreshed in data/atg.duckdb" in out
    assert _views(db) == RAW_VIEWS | {"aspects", "features", "atg_nodes", "atg_edges", "values"}


def test_a_run_outside_data_runs_says_no_database_was_refreshed(
    tmp_path: Path, tiny_collect, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    monkeypatch.chdir(tmp_path)
    assert collect_main(tiny_collect.args(Path("elsewhere/runs/c"))) == 0
    assert [line for line in capsys.readouterr().out.splitlines() if "database" in line] == [
        "no database refreshed: none beside elsewhere/runs (python -m analyze sql "
        '--runs elsewhere/runs --db elsewhere/atg.duckdb "SELECT ..." makes one)'
    ]
    run = Path("scratch/runs") / tiny_collect.reference.name  # a run is named by its folder
    shutil.copytree(tiny_collect.reference, run)
    assert transform_main([str(run)]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if "database" in line]
    assert lines == [
        "transform: no database refreshed: none beside scratch/runs (python -m analyze sql "
        '--runs scratch/runs --db scratch/atg.duckdb "SELECT ..." makes one)'
    ]
    assert not Path("scratch/atg.duckdb").exists()
    # One that is there is kept up to date.
    duckdb.connect("scratch/atg.duckdb").close()
    assert transform_main([str(run), "--force"]) == 0
    assert "transform: views refreshed in scratch/atg.duckdb" in capsys.readouterr().out
    assert {"aspects", "features"} <= _views(Path("scratch/atg.duckdb"))
