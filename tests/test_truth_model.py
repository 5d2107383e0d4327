"""The ground truth as a model library (`python -m analyze truth-model`): the truth of a coarse
real build loads as a model, its ring is the aspect map's arcs, and `use plan` plans on it."""

from __future__ import annotations

import json
import math

import pytest

from analyze.__main__ import main as analyze_main
from analyze.truth.ground_truth import read_truth
from analyze.truth.truth_model import map_ring, place_edges
from learn.library import load_library
from use.__main__ import main as use_main


@pytest.fixture(scope="module")
def truth_library(tmp_path_factory):
    """A real ORBIT+GRASP truth on a 30-degree map with 4 grasps per aspect, and its library."""
    root = tmp_path_factory.mktemp("oracle")
    flags = ["--actions", "orbit,grasp", "--step-deg", "30", "--validate", "0"]
    flags += ["--grasp-grid", "2,1,2", "--grasp-starts", "1", "--quiet"]
    assert analyze_main(["ground-truth", *flags, "--out", str(root / "truth")]) == 0
    args = ["truth-model", "--truth", str(root / "truth"), "--out", str(root / "models")]
    assert analyze_main(args) == 0
    return root


def test_the_truth_loads_as_a_model_with_the_maps_ring(truth_library) -> None:
    model = load_library(truth_library / "models")["ARcube"]
    truth = read_truth(truth_library / "truth")
    assert model.runs[0].policy == "truth" and model.budget == 0
    assert len(model.edges) == truth.edges.num_rows
    assert {(e.aspect_from, e.action, e.aspect_to) for e in model.edges} == {
        (r["aspect_from"], r["action"], r["aspect_to"]) for r in truth.edges.to_pylist()
    }
    assert {a for a, _ in model.aspects} >= set(truth.aspects)
    assert any(e.action == "RELEASE" for e in model.edges)
    # The 12 cells of the map: 8 arcs, each one- or two-cell wide, in the map's order.
    cells = [line.split(",", 1)[1] for line in
             (truth_library / "truth" / "aspect_map.csv").read_text().splitlines()[1:]]  # fmt: skip
    assert model.ring is not None and len(model.ring.labels) == len(dict.fromkeys(cells)) == 8
    widths = sorted(round(math.degrees(w)) for w in model.ring.widths)
    assert widths == [30] * 4 + [60] * 4


def test_an_aspect_on_two_arcs_has_no_ring() -> None:
    ring, _ = map_ring(["a", "b", "c", "c", "a"], 72.0)
    assert ring is not None and ring.labels == ("b", "c", "a")  # "a" wraps round the start
    assert [round(math.degrees(s)) for s in ring.starts] == [0, 72, 216]
    none, why = map_ring(["a", "b", "a", "c"], 90.0)
    assert none is None and "'a' covers 2 arcs" in why
    assert map_ring(["a"] * 4, 90.0)[0] is None


def test_use_plan_plans_on_the_truth_library(truth_library, tmp_path) -> None:
    out = tmp_path / "plan"
    args = ["plan", "--models", str(truth_library / "models"), "--goal", "held & tag=2"]
    args += ["--episodes", "2", "--budget", "6", "--out", str(out), "--quiet"]
    assert use_main([*args, "--db", str(tmp_path / "atg.duckdb")]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 2 and summary["mean_planned_success"] > 0.9


def test_truth_model_bad_input_is_one_line_and_exit_2(tmp_path, capsys) -> None:
    assert analyze_main(["truth-model", "--truth", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("analyze truth-model: error: ") and "\n" not in err
    assert analyze_main(["truth-model", "--object", "ARnothing"]) == 2
    assert "ARnothing" in capsys.readouterr().err
    assert not (tmp_path / "none").exists()


def test_the_lift_truths_place_edges_are_over_the_commanded_psi() -> None:
    """Each executed psi point stands for the psi nearer to it, the ends for all they clip to."""
    lifted = "ARtag:0 ARtag:4 | grasp lifted"
    chain = {
        "aspect_lifted": lifted,
        "places": [{"aspect": "A", "psi": -0.96}, {"aspect": "B", "psi": 0.35}],
    }
    rows = place_edges([chain, {"aspect_lifted": lifted, "places": [chain["places"][0]]}])
    cut = (-0.96 + 0.35) / 2
    low, high = (-math.pi, cut), (cut, math.pi)
    assert [(r["aspect_from"], r["action"], r["aspect_to"], r["n"]) for r in rows] == [
        (lifted, "PLACE", "A", 2), (lifted, "PLACE", "B", 1)]  # fmt: skip
    for row, (a, b) in zip(rows, (low, high), strict=True):
        assert row["mu"] == [pytest.approx((a + b) / 2)]
        assert row["sigma"] == [pytest.approx((b - a) ** 2 / 12)]  # a uniform's variance
