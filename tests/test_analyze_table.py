"""Table I from hand-made traces: statistics, layout, metrics, and one-line errors."""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import ttest_ind

from analyze.__main__ import main
from analyze.paper.table import (
    TableError,
    build_table,
    check_action_sets,
    check_truth,
    checkpoints_for,
    metrics,
    to_csv,
    to_markdown,
    welch_p,
    write_outputs,
)
from analyze.scores.error_trace import RunInfo, RunTrace
from learn import LearnerConfig


@dataclass(frozen=True)
class HandTruth:
    """Anything with `.orbit` and `.actions` serves as ground truth."""

    orbit: dict
    actions: tuple[str, ...]


def fake_trace(errors: list[float], run_id: str, converged_last: bool = False) -> RunTrace:
    """A trace whose error after action i is errors[i]."""
    n = len(errors)
    converged = np.zeros(n, dtype=bool)
    converged[-1] = converged_last
    steps = np.arange(1, n + 1)
    return RunTrace(
        run_id=run_id,
        reward_fn="diffvar",
        reward=np.ones(n),
        value=np.ones(n),
        edges=steps,
        orbit_edges=steps,
        mean_q=np.ones(n),
        converged=converged,
        error=np.array(errors, dtype=float),
        truth_found=np.minimum(steps, 4),
        final_q={},
    )


def traces() -> dict[str, list[RunTrace]]:
    # imsl: better and steadier; one imsl run stops after 3 actions (carried to 4).
    return {
        "imsl": [
            fake_trace([3.0, 2.0, 1.0, 0.5], "i0"),
            fake_trace([3.0, 2.2, 1.2, 0.7], "i1"),
            fake_trace([3.1, 2.1, 0.8], "i2", converged_last=True),
        ],
        "random": [
            fake_trace([3.1, 2.9, 2.5, 2.0], "r0"),
            fake_trace([3.1, 2.5, 2.0, 1.0], "r1"),
            fake_trace([3.0, 2.7, 2.6, 2.4], "r2"),
        ],
    }


def test_rows_are_mean_std_and_welch_per_checkpoint() -> None:
    table = build_table(traces(), (2, 4), ("ORBIT",), truth_edges=4)
    rows = table.rows
    assert [r.actions for r in rows] == [2, 4]
    imsl_at_4 = [0.5, 0.7, 0.8]  # the stopped run's final error is carried forward
    random_at_4 = [2.0, 1.0, 2.4]
    assert rows[1].proposed_mean == pytest.approx(np.mean(imsl_at_4))
    assert rows[1].proposed_std == pytest.approx(np.std(imsl_at_4, ddof=1))
    assert rows[1].baseline_std == pytest.approx(np.std(random_at_4, ddof=1))
    assert rows[1].p_value == pytest.approx(
        ttest_ind(imsl_at_4, random_at_4, equal_var=False).pvalue
    )


def test_welch_is_nan_where_undefined() -> None:
    assert math.isnan(welch_p([1.0], [2.0, 3.0]))
    assert math.isnan(welch_p([1.0, 1.0], [2.0, 2.0]))  # no variance anywhere: no test
    assert 0.0 < welch_p([1.0, 1.1], [2.0, 2.4]) < 1.0


def test_markdown_is_laid_out_like_the_paper() -> None:
    text = to_markdown(build_table(traces(), (2, 4), ("ORBIT",), truth_edges=4))
    lines = text.splitlines()
    header = lines.index("| \\|A\\| | p-value | Proposed | Rand+Memorize |")
    assert lines[header + 1] == "| ---: | ---: | ---: | ---: |"
    assert lines[header + 2].startswith("| 2 | ") and " ± " in lines[header + 2]
    assert lines[header + 3].startswith("| 4 | ")
    assert "1 of 3 imsl runs stopped early by Algorithm 1 (after 3 actions)" in text


def test_csv_and_metrics_carry_the_same_numbers(tmp_path: Path) -> None:
    table = build_table(traces(), (1, 2, 3, 4), ("ORBIT",), truth_edges=4)
    rows = list(csv.DictReader(io.StringIO(to_csv(table))))
    assert [int(r["actions"]) for r in rows] == [1, 2, 3, 4]
    assert float(rows[-1]["imsl_mean"]) == pytest.approx(table.rows[-1].proposed_mean)
    m = metrics(table)
    assert m["imsl"]["error_mean"] == pytest.approx(table.rows[-1].proposed_mean, abs=1e-6)
    assert m["p_value"] == pytest.approx(table.rows[-1].p_value, abs=1e-6)
    # random ends at mean 1.8; imsl's mean is first <= 1.8 after 3 actions.
    assert m["sample_efficiency"]["imsl_actions_to_match"] == 3
    assert m["imsl"]["stopped_early"] == 1 and m["truth_orbit_edges"] == 4
    written = write_outputs(table, tmp_path)
    assert sorted(p.name for p in written) == [
        "model_error.csv",
        "table_i.csv",
        "table_i.md",
        "table_metrics.json",
    ]
    assert json.loads((tmp_path / "table_metrics.json").read_text()) == json.loads(json.dumps(m))


def test_checkpoints_always_end_at_the_budget() -> None:
    assert checkpoints_for(500, 50) == tuple(range(50, 501, 50))
    assert checkpoints_for(30, 20) == (20, 30)
    assert checkpoints_for(10, 50) == (10,)


def info(run_id: str, actions: tuple[str, ...]) -> RunInfo:
    return RunInfo(
        Path(run_id), run_id, 0, "imsl", actions, 10, "complete", 10, "diffvar", {}, LearnerConfig()
    )


def test_mixed_action_sets_and_uncovered_truth_are_refused() -> None:
    assert check_action_sets([info("a", ("ORBIT",)), info("b", ("ORBIT",))]) == ("ORBIT",)
    with pytest.raises(TableError, match="runs mix action sets: orbit .* orbit,grasp"):
        check_action_sets([info("a", ("ORBIT",)), info("b", ("ORBIT", "GRASP"))])
    check_truth(HandTruth({("A", "B"): 1.0}, ("ORBIT", "GRASP")), ("ORBIT",))  # covers: fine
    with pytest.raises(TableError, match="built for orbit, the runs use orbit,grasp"):
        check_truth(HandTruth({("A", "B"): 1.0}, ("ORBIT",)), ("ORBIT", "GRASP"))
    with pytest.raises(TableError, match="no ORBIT edges"):
        check_truth(HandTruth({}, ("ORBIT",)), ("ORBIT",))


def test_missing_truth_is_one_line_and_exit_2(tmp_path: Path, capsys) -> None:
    code = main(
        [
            "table",
            "--truth",
            str(tmp_path / "nothing"),
            "--runs",
            str(tmp_path),
            "--trials",
            "1",
            "--steps",
            "10",
            "--quiet",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("analyze table: error: ") and "ground-truth" in err
    assert not any(tmp_path.iterdir())  # failed before collecting anything
