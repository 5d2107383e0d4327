"""The learner on real imsl ORBIT-only runs: a short one by default, a 300-step one (paper, Fig. 2:
reward is consumed) in the slow set."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from atglab.parts import read_table
from lab.aspect_survey import DOCUMENTED_ASPECTS
from learn import Model
from learn._run import load_config


@pytest.fixture(scope="module")
def short_run(short_orbit_run: Path) -> Path:
    return short_orbit_run


@pytest.fixture(scope="module")
def run(tmp_path_factory, collect_orbit_run) -> Path:
    return collect_orbit_run(tmp_path_factory.mktemp("runs") / "imsl-orbit-300", 300)


def test_a_short_run_replays_exactly_and_sees_only_documented_aspects(short_run: Path) -> None:
    log = read_table(short_run, "experiences").to_pylist()
    assert [r["step"] for r in log] == list(range(20))
    # Replayed with the run's own reward (the collector's, `meanvar`): only that one reproduces
    # the logged rewards once an edge is seen a second time.
    reward = json.loads((short_run / "manifest.json").read_text())["reward"]
    model = Model(load_config(short_run), reward)
    for r in log:
        update = model.update(
            r["aspect_before"], r["action"], r["rho"], r["aspect_after"], r["step"]
        )
        assert update.reward == r["reward"] and update.value == r["value"]
    seen = {r["aspect_before"] for r in log} | {r["aspect_after"] for r in log}
    # 20 coverage-driven ORBITs leave the first aspect for several others, all of them real views.
    assert seen <= DOCUMENTED_ASPECTS and len(seen) >= 4


@pytest.mark.slow
def test_finds_every_documented_aspect(run: Path) -> None:
    log = read_table(run, "experiences").to_pylist()
    seen = {r["aspect_before"] for r in log} | {r["aspect_after"] for r in log}
    assert seen == DOCUMENTED_ASPECTS


@pytest.mark.slow
def test_value_of_every_revisited_edge_falls(run: Path) -> None:
    log = read_table(run, "experiences").to_pylist()
    reward = json.loads((run / "manifest.json").read_text())["reward"]
    model = Model(load_config(run), reward)
    first: dict[tuple, float] = {}
    for r in log:
        update = model.update(
            r["aspect_before"], r["action"], r["rho"], r["aspect_after"], r["step"]
        )
        assert update.reward == r["reward"] and update.value == r["value"]  # replay is exact
        first.setdefault((r["aspect_before"], r["action"], r["aspect_after"]), update.value)
    # A value changes only when its edge is traversed again, and the second traversal earns the
    # drop from the prior width to the first sample variance, so an edge seen twice may still be
    # rising; from the third on, every edge's value has fallen below where it started.
    revisited = [k for k, e in model.atg.edges.items() if e.n >= 3]
    assert len(revisited) >= 0.75 * len(first)
    assert all(model.q.f[k] < first[k] for k in revisited)
    early = sum(first.values()) / len(first)
    assert sum(model.q.f.values()) / len(model.q.f) < early
