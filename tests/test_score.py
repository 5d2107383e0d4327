"""`python -m analyze score`: a real 20-action run against a real coarse ORBIT truth, checked by
hand from the run's experiences and the truth's edges; its CSV and JSON; its one-line errors; the
ground truth built on first use (slow)."""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from analyze.__main__ import main
from analyze.truth.cache import cache_dir, find_truth
from analyze.truth.ground_truth import read_truth
from atglab.parts import read_table


def _by_hand(run: Path, truth: Path) -> tuple[float, set, set]:
    """Model error, true transitions made and true transitions missing, from the raw tables: the
    learned ORBIT edge mean is the circular mean of its thetas, pi for a true edge never made."""
    rows = read_table(run, "experiences").to_pylist()
    edges = read_truth(truth).edges.to_pylist()
    true = {(r["aspect_from"], r["action"], r["aspect_to"]): r["mu"] for r in edges}
    thetas: dict[tuple, list[float]] = {}
    for r in rows:
        key = (r["aspect_before"], r["action"], r["aspect_after"])
        thetas.setdefault(key, []).append(r["rho"][0])
    errors = []
    for key, mu in true.items():
        got = thetas.get(key)
        if got is None:
            errors.append(math.pi)
            continue
        mean = math.atan2(np.sin(got).sum(), np.cos(got).sum())
        errors.append(abs((mean - mu[0] + math.pi) % (2 * math.pi) - math.pi))
    made = set(thetas) & set(true)
    return float(np.mean(errors)), made, set(true) - made


def test_score_of_a_real_run_matches_the_hand_count(
    short_orbit_run: Path, coarse_truth: Path, tmp_path: Path, capsys
) -> None:
    out_csv, out_json = tmp_path / "s.csv", tmp_path / "s.json"
    argv = ["score", str(short_orbit_run), "--truth", str(coarse_truth), "--every", "8"]
    assert main([*argv, "--csv", str(out_csv), "--json", str(out_json)]) == 0
    error, made, missing = _by_hand(short_orbit_run, coarse_truth)
    text = capsys.readouterr().out
    truth_edges = read_truth(coarse_truth).edges.num_rows
    assert f"| 20 | {error:.3f} | {len(made)} of {truth_edges} |" in text
    assert f"Missing transitions ({len(missing)} of {truth_edges}):" in text

    rows = list(csv.DictReader(out_csv.open()))
    assert [int(r["actions_executed"]) for r in rows] == [8, 16, 20]  # every 8, and the last
    assert float(rows[-1]["model_error"]) == pytest.approx(error, abs=1e-6)
    assert int(rows[-1]["found"]) == len(made) and int(rows[-1]["truth_edges"]) == truth_edges
    assert rows[0]["object"] == "ARcube" and rows[0]["actions"] == "orbit"

    (run,) = json.loads(out_json.read_text())["runs"]
    assert {tuple(e) for e in run["missing"]} == missing
    assert run["steps"] == 20 and run["truth_dir"] == str(coarse_truth)
    assert run["checkpoints"][-1]["found"] == len(made)
    # Transitions made are never unmade.
    found = [c["found"] for c in run["checkpoints"]]
    assert found == sorted(found)


def _error(capsys, argv: list[str]) -> str:
    assert main(argv) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def test_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, tiny_collect, coarse_truth: Path, capsys
) -> None:
    line = _error(capsys, ["score", str(tmp_path)])
    assert line.startswith("analyze score: error: ") and "not a run folder" in line
    # The tiny run used ORBIT and GRASP; the coarse truth knows ORBIT only.
    line = _error(capsys, ["score", str(tiny_collect.reference), "--truth", str(coarse_truth)])
    assert "ground truth was built for orbit" in line and "orbit,grasp" in line
    line = _error(capsys, ["score", str(tiny_collect.reference), "--truth", str(tmp_path)])
    assert "no usable ground truth" in line
    with pytest.raises(SystemExit) as exit_:  # argparse's usage error
        main(["score", str(tiny_collect.reference), "--every", "0"])
    assert exit_.value.code == 2 and "--every" in capsys.readouterr().err


def test_a_truth_is_reused_only_when_built_for_the_object_and_actions(
    coarse_truth: Path, tmp_path: Path
) -> None:
    root = tmp_path / "gt"
    assert find_truth("ARcube", ("ORBIT",), root) is None
    place = cache_dir("ARcube", ("ORBIT",), root)
    assert place == root / "ARcube-orbit"
    shutil.copytree(coarse_truth, place)
    assert find_truth("ARcube", ("ORBIT",), root) is None  # a 30-degree map, not the default
    summary = json.loads((place / "summary.json").read_text())
    (place / "summary.json").write_text(json.dumps(summary | {"step_deg": 2.0}))
    assert find_truth("ARcube", ("ORBIT",), root) == place
    assert find_truth("ARcube", ("ORBIT", "GRASP"), root) is None
    assert find_truth("ARcube-mirror", ("ORBIT",), root) is None


@pytest.mark.parametrize(
    ("obj", "grid", "reused"),
    [
        ("ARcube", None, False),  # a cube's lift truth without the lift map is built again
        ("ARcube", [21, 15], True),
        ("ARcube-mirror", None, False),
        ("ARcube-mirror", [3, 3], False),  # not the default map
        ("ARbox", None, True),  # no map fits a box: its chains are its truth
    ],
)
def test_a_lift_truth_is_reused_only_with_the_default_lift_map_where_one_fits(
    tmp_path: Path, obj: str, grid: list[int] | None, reused: bool
) -> None:
    actions = ("ORBIT", "GRASP", "LIFT", "PLACE")
    place = cache_dir(obj, actions, tmp_path)
    place.mkdir(parents=True)
    summary = {"actions": list(actions), "seed": 0, "step_deg": 2.0}
    if obj != "ARcube":
        summary["object"] = obj
    if grid is not None:
        summary["lift_map_grid"] = grid
    (place / "summary.json").write_text(json.dumps(summary))
    assert (find_truth(obj, actions, tmp_path) == place) is reused
