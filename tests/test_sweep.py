"""`analyze sweep`: bad specs refused before anything starts; a tiny real sweep end to end."""

from __future__ import annotations

from pathlib import Path

import duckdb
import pyarrow.parquet as pq
import pytest
from PIL import Image

from analyze.__main__ import main
from analyze.sweeps.spec import SpecError, load_sweep
from analyze.sweeps.sweep import RESULTS_SCHEMA, run_sweep
from analyze.trials.runner import InlineExecutor, LocalProcessPool


def _spec(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


GOOD = """
truth = "{truth}"
every = 2
[grid]
policies = ["imsl", "random"]
trials = 1
budgets = [4]
"""


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("bogus = 1\n", "unknown key 'bogus'"),
        ("[grid]\npolices = ['imsl']\n", "unknown key 'grid.polices'"),
        ("[grid]\npolicies = []\n", "grid.policies is empty"),
        ("[grid]\ntrials = 0\n", "grid.trials = 0"),
        ("[grid]\nrules = ['plan', 'plan']\n", "'plan' is given twice"),
        ("[grid]\nrewards = ['bogus']\n", "unknown value 'bogus'"),
        ("[grid]\nbudgets = [0]\n", "grid.budgets"),
        (
            'folder = "{policy}-t{trial}"\n[grid]\nrules = ["plan", "coverage"]\n',
            "would share the folder",
        ),
        ('folder = "{nope}"\n', "bad field 'nope'"),
        ('runs = "s3://bucket/runs"\n', "(s3://) is not supported"),
        ("every = 'x'\n", "every"),
        ("[grid\n", "not valid TOML"),
        ("[grid]\nobjects = ['ARteapot']\n", "unknown object 'ARteapot'"),
        ('truth = "t"\n[grid]\nobjects = ["ARcube", "ARbox"]\n', "need '{object}'"),
    ],
)
def test_a_bad_spec_exits_2_with_one_line_and_starts_nothing(tmp_path, capsys, text, needle):
    sweeps = tmp_path / "sweeps"
    code = main(["sweep", str(_spec(tmp_path, text)), "--sweeps", str(sweeps), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and needle in err and "s.toml" in err, err
    assert not sweeps.exists()  # no sweep folder, no run folder: nothing started


def test_the_plan_is_the_full_grid_with_paired_seeds(tmp_path) -> None:
    text = '[grid]\npolicies = ["imsl", "random"]\nrules = ["plan", "coverage"]\ntrials = 3\n'
    sweep = load_sweep(_spec(tmp_path, text), tmp_path / "sweeps")
    assert len(sweep.runs) == 12 and len({r.run_dir for r in sweep.runs}) == 12
    seeds = {(r.coords.trial, r.seed) for r in sweep.runs}
    assert len(seeds) == 3  # trial k has one seed, whatever the variant
    run = sweep.runs[0]
    assert run.run_dir == (tmp_path / "sweeps/s/runs/ARcube-imsl-plan-diffvar-orbit-b500-r0-t0")
    assert {(r.coords.rule, r.config.learner.rule) for r in sweep.runs} == {
        ("plan", "plan"),
        ("coverage", "coverage"),
    }
    two = load_sweep(_spec(tmp_path, '[grid]\nobjects = ["ARcube", "ARbox"]\n'), tmp_path)
    assert {r.config.world.object for r in two.runs} == {"ARcube", "ARbox"}
    assert two.truth == {
        "ARcube": Path("data/ground_truth"),
        "ARbox": Path("data/ground_truth/ARbox"),
    }
    with pytest.raises(SpecError, match="no such config file"):
        load_sweep(_spec(tmp_path, 'config = "missing.toml"\n'))


def test_a_clash_or_missing_truth_exits_2_and_changes_nothing(tmp_path, capsys) -> None:
    sweeps = tmp_path / "sweeps"
    spec = _spec(tmp_path, GOOD.format(truth=tmp_path / "no-truth"))
    assert main(["sweep", str(spec), "--sweeps", str(sweeps), "--quiet"]) == 2
    assert "no usable ground truth" in capsys.readouterr().err
    assert not sweeps.exists()
    # A folder of the plan already holds something that is not this run: refused, untouched.
    mine = sweeps / "s/runs/ARcube-random-plan-diffvar-orbit-b4-r0-t0/notes.txt"
    mine.parent.mkdir(parents=True)
    mine.write_text("mine")
    assert main(["sweep", str(spec), "--sweeps", str(sweeps), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "not empty and has no manifest" in err, err
    assert sorted(p.name for p in sweeps.rglob("*")) == sorted(
        ["s", "runs", mine.parent.name, "notes.txt"]
    )
    assert mine.read_text() == "mine"


class NoTasks:
    """An executor that fails if asked to run anything: a finished sweep must skip every run."""

    def map(self, fn, tasks):
        assert not tasks, f"{len(tasks)} runs were started again"
        return iter(())


class Faulty:
    """Wraps an executor so the first task started anywhere kills its worker after a commit."""

    def __init__(self, inner, marker: Path, die_once) -> None:
        self.inner, self.marker, self.die_once = inner, marker, die_once

    def map(self, fn, tasks):
        return self.inner.map(self.die_once(fn, self.marker, after_commits=1), tasks)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory, coarse_truth):
    root = tmp_path_factory.mktemp("sweep")
    text = GOOD.format(truth=coarse_truth) + "\n"
    (root / "tiny.toml").write_text(text.replace("every = 2", 'every = 2\nconfig = "c.toml"'))
    (root / "c.toml").write_text("commit_every = 2\n")
    return root


def _load(tiny: Path, sweeps: str):
    import os

    cwd = os.getcwd()
    os.chdir(tiny)  # the spec's config path is relative to the working folder
    try:
        return load_sweep(tiny / "tiny.toml", tiny / sweeps)
    finally:
        os.chdir(cwd)


def _parts(sweep) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(sweep.results_dir.glob("part-*.parquet"))}


@pytest.fixture(scope="module")
def inline_sweep(tiny):
    sweep = _load(tiny, "inline")
    table = run_sweep(sweep, InlineExecutor(), progress=False, db=tiny / "atg.duckdb")
    return sweep, table


@pytest.mark.slow
def test_a_sweep_writes_results_view_and_summary_and_skips_when_done(tiny, inline_sweep, capsys):
    sweep, table = inline_sweep
    assert table.schema.equals(RESULTS_SCHEMA)
    assert table.num_rows == 2 * 2  # 2 runs x checkpoints 2 and 4
    assert set(table.column("policy").to_pylist()) == {"imsl", "random"}
    assert table.column("actions").to_pylist() == [2, 4, 2, 4]
    parts = _parts(sweep)
    assert len(parts) == 2
    for name in parts:
        assert pq.read_table(sweep.results_dir / name).schema.equals(RESULTS_SCHEMA)
    con = duckdb.connect(str(tiny / "atg.duckdb"), read_only=True)
    rows = con.sql("SELECT policy, count(*) FROM sweep_results GROUP BY ALL ORDER BY 1").fetchall()
    con.close()
    assert rows == [("imsl", 2), ("random", 2)]
    # analyze sql keeps the view through its refresh, and its sandbox lets it read the parts.
    sql = "SELECT count(*) AS n FROM sweep_results"
    assert main(["sql", sql, "--db", str(tiny / "atg.duckdb"), "--runs", str(tiny / "runs")]) == 0
    assert "|   4 |" in capsys.readouterr().out
    summary = (sweep.out / "summary.md").read_text()
    assert "| ARcube | imsl | plan | diffvar | orbit | 4 | 1 |" in summary
    with Image.open(sweep.out / "error_vs_actions.png") as image:
        assert image.size[0] > 300
    again = run_sweep(sweep, NoTasks(), progress=False, db=None)  # everything is there
    assert again.equals(table) and _parts(sweep) == parts


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pool", "ray"])
def test_a_worker_killed_mid_sweep_loses_nothing(name, request, tiny, inline_sweep, die_once):
    if name == "ray":
        request.getfixturevalue("ray_local")
        from analyze.trials.ray_executor import RayExecutor

        inner = RayExecutor()
    else:
        inner = LocalProcessPool(2)
    sweep = _load(tiny, name)
    marker = tiny / f"died-{name}"
    run_sweep(sweep, Faulty(inner, marker, die_once), progress=False, db=None)
    assert marker.exists(), "the fault was never injected"
    assert _parts(sweep) == _parts(inline_sweep[0])  # the results table, byte for byte


def test_the_shipped_example_is_the_40_run_sweep(tmp_path) -> None:
    sweep = load_sweep(Path(__file__).resolve().parents[1] / "sweeps/rules.toml", tmp_path)
    assert len(sweep.runs) == 40 and {r.coords.budget for r in sweep.runs} == {300}
    small = load_sweep(Path(__file__).resolve().parents[1] / "sweeps/small.toml", tmp_path)
    assert len(small.runs) == 12 and small.every == 25


def test_the_view_reads_every_sweeps_parts_in_analyze_sql(tmp_path, capsys) -> None:
    import pyarrow as pa

    from analyze.sweeps.sweep import create_view, write_part

    row = {f.name: [0 if pa.types.is_integer(f.type) else None] for f in RESULTS_SCHEMA}
    row |= {"sweep": ["a"], "error": [1.5], "converged": [False]}
    for sweep in ("a", "b"):
        part = tmp_path / "sweeps" / sweep / "results" / "part-r.parquet"
        write_part(part, pa.table(row | {"sweep": [sweep]}, schema=RESULTS_SCHEMA), "key")
    db = tmp_path / "atg.duckdb"
    create_view(db, tmp_path / "sweeps")
    sql = "SELECT string_agg(sweep, ',' ORDER BY sweep) AS s FROM sweep_results"
    assert main(["sql", sql, "--db", str(db), "--runs", str(tmp_path / "runs")]) == 0
    assert "a,b" in capsys.readouterr().out
