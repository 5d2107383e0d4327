"""Ground truth: the pure edge computation, and a reduced real build that is deterministic."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analyze.__main__ import main
from analyze.ground_truth import AspectMap, TruthError, orbit_truth, read_truth, regions
from lab.aspect_survey import DOCUMENTED_ASPECTS


def test_orbit_truth_on_a_two_region_map() -> None:
    # Half the circle is A, half is B: from A, staying in A has mean 0 (symmetric), going to B
    # has mean pi (the far half), and every start/theta pair is counted once.
    n = 36
    amap = AspectMap(
        np.array([k * 2 * math.pi / n for k in range(n)]), ["A"] * (n // 2) + ["B"] * (n // 2)
    )
    truth = orbit_truth(amap)
    assert set(truth) == {("A", "A"), ("A", "B"), ("B", "A"), ("B", "B")}
    assert sum(count for _, count, _ in truth.values()) == n * n
    assert abs(truth[("A", "A")][0]) < 1e-9
    assert abs(abs(truth[("A", "B")][0]) - math.pi) < 0.1 + 1e-9
    widths = regions(amap)
    assert widths["A"][0] == pytest.approx(180.0)


@pytest.mark.slow
def test_reduced_build_is_deterministic_and_finds_the_documented_aspects(tmp_path) -> None:
    outs = [tmp_path / "a", tmp_path / "b"]
    for out in outs:
        assert (
            main(
                [
                    "ground-truth",
                    "--out",
                    str(out),
                    "--actions",
                    "orbit",
                    "--step-deg",
                    "10",
                    "--validate",
                    "4",
                    "--quiet",
                ]
            )
            == 0
        )
    files = sorted(
        p.relative_to(outs[0]) for p in outs[0].rglob("*") if p.is_file() and p.suffix != ".png"
    )
    assert files
    for rel in files:
        assert (outs[0] / rel).read_bytes() == (outs[1] / rel).read_bytes(), rel
    truth = read_truth(outs[0])
    assert set(truth.aspects) == DOCUMENTED_ASPECTS
    assert len(truth.orbit) == 64
    assert truth.actions == ("ORBIT",)
    assert (outs[0] / "aspect_regions.png").stat().st_size > 0


def test_missing_truth_is_a_clear_error(tmp_path) -> None:
    with pytest.raises(TruthError, match="ground-truth"):
        read_truth(tmp_path / "nothing")
