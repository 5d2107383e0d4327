"""error_trace on hand-made experience logs: checkpoints, carry-forward, and a slow oracle."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from analyze.scores.compare import compare_rewards, stop_step
from analyze.scores.error_trace import TraceError, error_trace, read_run_info, trace_run
from analyze.scores.model_error import model_error
from atglab.config_io import to_dict
from atglab.parts import write_part
from atglab.schemas import EXPERIENCES
from learn import LearnerConfig, replay, validate

TRUTH = {("A", "B"): 1.0, ("B", "C"): 2.0, ("C", "A"): -3.0, ("A", "A"): 0.0}
# The hand-made logs below were written for the paper's backup (alpha = gamma = 0.5) and a stop on
# values alone.
CONFIG = LearnerConfig(alpha=0.5, gamma=0.5, stop_visits=0)


def make_table(
    rows: list[tuple[str, str, list[float], str]], run_id: str = "hand", reward: str = "diffvar"
) -> pa.Table:
    """An experiences table from (s, action, rho, s') rows, logged reward/value from replay."""
    columns: dict[str, list] = {name: [] for name in EXPERIENCES.names}
    for step, (s, action, rho, s2) in enumerate(rows):
        for name, value in (
            ("run_id", run_id),
            ("step", step),
            ("action", action),
            ("rho", rho),
            ("aspect_before", s),
            ("aspect_after", s2),
            ("selection", "coverage"),
            ("reward", None),
            ("value", None),
            ("sim_time_start", float(step)),
            ("sim_time_end", step + 1.0),
            ("converged", True),
            ("centre", None),
        ):
            columns[name].append(value)
    table = pa.Table.from_pydict(columns, schema=EXPERIENCES)
    result = replay(validate(table), reward, CONFIG)
    table = table.set_column(
        EXPERIENCES.get_field_index("reward"), "reward", pa.array(result.rewards)
    )
    return table.set_column(EXPERIENCES.get_field_index("value"), "value", pa.array(result.values))


# A walk A -> B -> C -> A with noisy thetas, a self-loop, and a GRASP in between.
WALK = [
    ("A", "ORBIT", [0.8], "B"),
    ("B", "ORBIT", [2.1], "C"),
    ("C", "ORBIT", [3.0], "A"),
    ("A", "ORBIT", [1.1], "B"),
    ("B", "ORBIT", [1.9], "C"),
    ("C", "ORBIT", [-2.9], "A"),
    ("A", "GRASP", [0.0, 0.0, 0.05], "A"),
    ("A", "ORBIT", [0.05], "A"),
    ("A", "ORBIT", [1.0], "B"),
    ("B", "ORBIT", [2.0], "C"),
]


def test_error_after_one_action_is_pi_for_every_missing_edge() -> None:
    trace = error_trace(validate(make_table(WALK[:1])), "diffvar", CONFIG, TRUTH)
    # Learned (A, B) = 0.8 against 1.0; the other three true edges are undiscovered.
    assert trace.error[0] == pytest.approx((0.2 + 3 * math.pi) / 4)
    assert trace.truth_found[0] == 1 and trace.orbit_edges[0] == 1


def test_every_step_matches_a_full_replay_of_the_prefix() -> None:
    """The incremental trace against the obvious slow version: replay each prefix from scratch."""
    log = validate(make_table(WALK))
    trace = error_trace(log, "diffvar", CONFIG, TRUTH)
    for k in range(1, len(WALK) + 1):
        prefix = replay(validate(make_table(WALK[:k])), "diffvar", CONFIG)
        f = prefix.model.q.f
        means = prefix.model.atg.orbit_means()
        assert trace.error[k - 1] == model_error(means, TRUTH)
        assert trace.edges[k - 1] == len(prefix.model.atg.edges)
        assert trace.orbit_edges[k - 1] == len(means)
        assert trace.mean_q[k - 1] == pytest.approx(sum(f.values()) / len(f))
        assert trace.converged[k - 1] == prefix.model.converged()
        assert trace.reward[k - 1] == prefix.rewards[-1]
    assert trace.reproduces_log


def test_checkpoints_pick_the_state_after_that_many_actions() -> None:
    trace = error_trace(validate(make_table(WALK)), "diffvar", CONFIG, TRUTH, snapshot_at=[3, 6])
    assert trace.at("error", [1, 5, 10]).tolist() == [
        trace.error[0],
        trace.error[4],
        trace.error[9],
    ]
    assert trace.at("edges", [3]).tolist() == [3]
    assert set(trace.q_at(3)) == {("A", "ORBIT", "B"), ("B", "ORBIT", "C"), ("C", "ORBIT", "A")}
    assert trace.q_at(10) == trace.final_q
    with pytest.raises(TraceError, match="did not stop by convergence"):
        trace.at("error", [11])  # a run cut short is never silently extended
    with pytest.raises(TraceError, match="no value snapshot"):
        trace.q_at(4)


def converging_rows(n: int) -> list[tuple[str, str, list[float], str]]:
    # The same theta over and over: the variance stops changing, diffvar gives 0 and f decays
    # by (1 - alpha (1 - gamma)) = 0.75 per step, below epsilon = 0.01 after ~15 steps.
    return [("A", "ORBIT", [0.0], "A")] * n


def test_a_converged_run_carries_its_final_model_forward() -> None:
    trace = error_trace(validate(make_table(converging_rows(30))), "diffvar", CONFIG, TRUTH)
    assert trace.converged[-1] and trace.stop_step is not None and trace.stop_step < 30
    # Error: (A, A) learned exactly, the three others missing.
    assert trace.at("error", [30, 50, 500]).tolist() == [3 * math.pi / 4] * 3
    assert trace.q_at(500) == trace.final_q
    curve = trace.curve("mean_q", 40)
    assert len(curve) == 40 and np.all(curve[30:] == curve[29])
    assert np.isnan(trace.curve("reward", 40)[30:]).all()  # no rewards for actions never taken


def test_a_short_run_that_did_not_converge_is_not_carried() -> None:
    trace = error_trace(validate(make_table(converging_rows(5))), "diffvar", CONFIG, TRUTH)
    assert trace.stop_step is None
    with pytest.raises(TraceError, match="has 5 actions"):
        trace.curve("error", 6)


def test_without_truth_the_error_series_are_absent() -> None:
    trace = error_trace(validate(make_table(WALK)), "diffvar", CONFIG)
    assert trace.error is None and trace.truth_found is None
    with pytest.raises(TraceError, match="no series 'error'"):
        trace.at("error", [5])


def test_stop_step_from_values_matches_the_models_own_test() -> None:
    """compare's O(n) stop test from the value trace against Model.converged after each step."""
    for rows in (converging_rows(40), WALK + converging_rows(30), WALK):
        log = validate(make_table(rows))
        keys = list(zip(log.aspect_before, log.action, log.aspect_after, strict=True))
        for reward in ("diffvar", "novelty", "infogain"):
            trace = error_trace(log, reward, CONFIG)
            result = replay(log, reward, CONFIG)
            assert stop_step(keys, result.values, CONFIG.epsilon) == trace.stop_step


def test_compare_summarises_each_reward_on_the_same_graph() -> None:
    log = validate(make_table(converging_rows(40)))
    summaries = compare_rewards(log, ["diffvar", "novelty"], CONFIG)
    assert [s.reward for s in summaries] == ["diffvar", "novelty"]
    assert summaries[0].edges == summaries[1].edges == 1  # the graph ignores the reward
    # diffvar is spent once the variance stops changing; novelty's 1/n keeps f near 2/n > 0.01.
    assert summaries[0].stop_step is not None and summaries[1].stop_step is None
    assert summaries[0].hot_edges == 0 and summaries[1].hot_edges == 1
    assert summaries[1].reward_total > summaries[0].reward_total


def write_run(run_manifest, folder: Path, rows, status: str = "complete", **manifest) -> Path:
    """A run folder as the collector leaves it, without simulating anything."""
    table = make_table(rows, run_id=folder.name)
    write_part(folder, "experiences", 0, table)
    data = {
        "run_id": folder.name,
        "seed": 1,
        "policy": "imsl",
        "reward": "diffvar",
        "actions": ["ORBIT"],
        "steps": len(rows),
        "status": status,
        "steps_committed": len(rows),
        "config": {},
        "extra": {"learner": to_dict(CONFIG)},
    }
    return run_manifest(folder, **(data | manifest))


def test_trace_run_reads_the_runs_reward_and_config(tmp_path: Path, run_manifest) -> None:
    run = write_run(run_manifest, tmp_path / "run", WALK)
    info, trace = trace_run(run, TRUTH)
    assert info.policy == "imsl" and info.actions == ("ORBIT",) and info.learner == CONFIG
    assert trace.reproduces_log and trace.n == len(WALK)
    # Another learner config than the one logged gives other values: flagged, not hidden.
    other = to_dict(LearnerConfig(alpha=0.25))
    write_run(run_manifest, tmp_path / "other", WALK, extra={"learner": other})
    assert not trace_run(tmp_path / "other", TRUTH)[1].reproduces_log


def test_unusable_runs_fail_with_one_line(tmp_path: Path, run_manifest) -> None:
    with pytest.raises(TraceError, match="no manifest"):
        read_run_info(tmp_path)
    (tmp_path / "manifest.json").write_text("{not json")
    with pytest.raises(TraceError, match="not a valid manifest"):
        read_run_info(tmp_path)
    run = write_run(run_manifest, tmp_path / "run", WALK)
    for part in (run / "experiences").glob("*.parquet"):
        part.unlink()
    with pytest.raises(TraceError, match="no parts") as err:
        trace_run(run)
    assert "\n" not in str(err.value)


def test_the_forward_model_is_traced_under_both_densities() -> None:
    from analyze.scores.forward_model import orbit_queries
    from analyze.scores.forward_model import score as forward_score
    from analyze.truth.offline_world import WorldData
    from learn import Model

    # A three-region circle, A B C, and the hand-made walk scored on it every 3 actions.
    n = 90
    phi = np.arange(n) * 2 * math.pi / n - math.pi
    queries = orbit_queries(WorldData(phi, tuple(["A"] * 30 + ["B"] * 30 + ["C"] * 30), ()), 45)
    table = make_table(WALK)
    trace = error_trace(validate(table), "diffvar", CONFIG, forward=[queries], forward_every=3)
    assert set(trace.forward) == {"orbit_ll", "orbit_kl", "orbit_student_ll", "orbit_student_kl"}
    model = Model(CONFIG, "diffvar")
    log = validate(table)
    for i in range(log.n):  # the last action is always scored
        model.update(log.aspect_before[i], log.action[i], log.rho(i), log.aspect_after[i], i)
    last = log.n - 1
    for predictive, tag in (("plugin", ""), ("student", "_student")):
        assert (
            trace.forward[f"orbit{tag}_ll"][last]
            == forward_score(model.atg, queries, predictive=predictive).log_likelihood
        )
    assert trace.forward["orbit_student_ll"][last] != trace.forward["orbit_ll"][last]
