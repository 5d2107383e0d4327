"""Table, figures and compare end to end on a tiny configuration, with the real collector.

2 trials x (imsl, random) x 30 ORBIT actions, plus 2 imsl ORBIT+GRASP trials for Fig. 4, run on
two worker processes; ground truth from the real builder on a coarse 30-degree map.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from PIL import Image

from analyze.__main__ import main
from analyze.paper.figures import FILES
from analyze.trials.runner import InlineExecutor, run_trials
from atglab.seeding import spawn_seeds
from collect.settings import CollectConfig

TRIALS, STEPS, EVERY, ROOT = 2, 30, 10, 3

# Eight real runs and a ground-truth build: the whole module belongs to the slow set.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("pipeline")
    paths = {"truth": root / "truth", "runs": root / "runs", "out": root / "results"}
    assert (
        main(
            [
                "ground-truth",
                "--actions",
                "orbit",
                "--step-deg",
                "30",
                "--validate",
                "0",
                "--quiet",
                "--out",
                str(paths["truth"]),
            ]
        )
        == 0
    )
    # figures runs everything it needs (both policies ORBIT, imsl ORBIT+GRASP); table reuses.
    assert main(["figures", *_flags(paths), "--workers", "2"]) == 0
    assert main(["table", *_flags(paths), "--reuse-only"]) == 0
    return paths


def _flags(paths: dict[str, Path]) -> list[str]:
    return [
        "--trials",
        str(TRIALS),
        "--steps",
        str(STEPS),
        "--every",
        str(EVERY),
        "--root-seed",
        str(ROOT),
        "--runs",
        str(paths["runs"]),
        "--truth",
        str(paths["truth"]),
        "--out",
        str(paths["out"]),
        "--quiet",
    ]


def test_trials_are_paired_runs_seeded_from_the_root(world) -> None:
    seeds = spawn_seeds(ROOT, TRIALS)
    names = sorted(p.name for p in world["runs"].iterdir())
    assert names == sorted(
        f"trial-{p}-{a}-t{k}"
        for k in range(TRIALS)
        for p, a in (("imsl", "orbit"), ("random", "orbit"), ("imsl", "orbit-grasp"))
    )
    for name in names:
        manifest = json.loads((world["runs"] / name / "manifest.json").read_text())
        assert manifest["status"] == "complete"
        assert manifest["seed"] == seeds[int(name[-1])]  # same seed for both policies of trial k


def test_table_files_have_one_row_per_checkpoint(world) -> None:
    out = world["out"]
    md = (out / "table_i.md").read_text()
    assert "| \\|A\\| | p-value | Proposed | Rand+Memorize |" in md
    rows = list(csv.DictReader((out / "table_i.csv").open()))
    assert [int(r["actions"]) for r in rows] == [10, 20, 30]
    for row in rows:
        assert 0.0 <= float(row["imsl_mean"]) <= 3.1416 and 0.0 <= float(row["random_mean"])
    runs = list(csv.DictReader((out / "model_error.csv").open()))
    assert len(runs) == 2 * TRIALS * 3
    metrics = json.loads((out / "table_metrics.json").read_text())
    assert metrics["actions"] == STEPS and metrics["imsl"]["trials"] == TRIALS
    assert metrics["truth_orbit_edges"] > 0 and metrics["imsl"]["orbit_edges_mean"] > 0


def test_figures_are_readable_pngs(world) -> None:
    for name in FILES.values():
        with Image.open(world["out"] / name) as image:
            assert image.format == "PNG"
            width, height = image.size
            assert width >= 600 and height >= 300


def test_a_second_run_reuses_every_trial(world) -> None:
    before = {p: p.stat().st_mtime_ns for p in world["runs"].glob("*/manifest.json")}
    runs = run_trials(
        ("imsl", "random"),
        TRIALS,
        STEPS,
        ("ORBIT",),
        ROOT,
        world["runs"],
        InlineExecutor(),
        CollectConfig(),
        progress=False,
    )
    assert all(r.reused for r in runs)
    assert {p: p.stat().st_mtime_ns for p in before} == before


def test_a_clashing_plan_is_refused_with_one_line(world, capsys) -> None:
    flags = _flags(world)
    flags[flags.index("--steps") + 1] = str(STEPS + 1)
    assert main(["table", *flags]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "steps 30, wanted 31" in err


def test_truth_without_the_runs_actions_is_refused(world, capsys) -> None:
    assert main(["table", *_flags(world), "--actions", "orbit,grasp"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "built for orbit, the runs use orbit,grasp" in err


def test_explicit_runs_of_mixed_action_sets_are_refused(world, capsys) -> None:
    dirs = [
        str(world["runs"] / n)
        for n in ("trial-imsl-orbit-t0", "trial-random-orbit-t0", "trial-imsl-orbit-grasp-t0")
    ]
    assert (
        main(
            [
                "table",
                *dirs,
                "--truth",
                str(world["truth"]),
                "--out",
                str(world["out"] / "mixed"),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "runs mix action sets" in err
    # The same runs without the odd one out make a table.
    assert (
        main(
            [
                "table",
                *dirs[:2],
                "--truth",
                str(world["truth"]),
                "--every",
                "15",
                "--out",
                str(world["out"] / "explicit"),
            ]
        )
        == 0
    )
    rows = list(csv.DictReader((world["out"] / "explicit" / "table_i.csv").open()))
    assert [int(r["actions"]) for r in rows] == [15, 30]


def test_compare_tabulates_each_reward(world, capsys, tmp_path) -> None:
    run = world["runs"] / "trial-imsl-orbit-t0"
    out = tmp_path / "compare.csv"
    assert (
        main(["compare", str(run), "--rewards", "diffvar,novelty,infogain", "--csv", str(out)]) == 0
    )
    text = capsys.readouterr().out
    assert "| reward | actions | edges |" in text
    rows = list(csv.DictReader(out.open()))
    assert [r["reward"] for r in rows] == ["diffvar", "novelty", "infogain"]
    assert len({r["edges"] for r in rows}) == 1  # the same graph under every reward
    assert all(int(r["actions"]) == STEPS for r in rows)


def test_compare_names_the_known_rewards(world, capsys) -> None:
    assert (
        main(
            [
                "compare",
                str(world["runs"] / "trial-imsl-orbit-t0"),
                "--rewards",
                "diffvar,curiosity",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'curiosity'" in err
    assert "known: diffvar, novelty, infogain" in err


def test_table_out_naming_a_file_is_one_line_and_changes_nothing(world, capsys, tmp_path) -> None:
    """`analyze table --out FILE` is one line and exit 2, the file untouched."""
    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    flags = _flags(world)
    flags[flags.index("--out") + 1] = str(a_file)
    assert main(["table", *flags]) == 2
    err = capsys.readouterr().err
    assert err.startswith("analyze table: error: ") and err.count("\n") == 1
    assert str(a_file) in err and a_file.read_text() == "x"
    assert not [p for p in tmp_path.rglob("*") if p.name.endswith(".tmp")]
