"""Trials over the action sets: `analyze score --summary` tabulates lift runs per policy (mean
(min-max) of the transitions of mass >= 1 % found, mean ORBIT error), and `analyze figures` draws
Fig. 4 over the three action sets from real tiny runs of each set and policy, or says in one line
why it does not; bad input is one line and exit code 2."""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

import pytest
from PIL import Image

from analyze.__main__ import main
from analyze.paper.action_sets import FILE
from analyze.paper.figures import FILES
from analyze.scores.run_score import Checkpoint, RunScore
from analyze.scores.summary import SummaryError, summarise, summary_markdown
from collect.__main__ import main as collect_main

# Short budgets of their own per set, so each panel of the figure has its own x range.
SETS = {"orbit": 6, "orbit,grasp": 8, "orbit,grasp,lift,place": 8}


@pytest.fixture(scope="module")
def runs(tmp_path_factory, hand_lift_truth) -> dict[str, Path]:
    """One real run per action set and policy (seed 0), and a hand-made lift truth of them all."""
    root = tmp_path_factory.mktemp("trials")
    out: dict[str, Path] = {}
    for actions, steps in SETS.items():
        for policy in ("imsl", "random"):
            name = f"{policy}-{actions.replace(',', '-')}"
            args = ["--actions", actions, "--steps", str(steps), "--seed", "0", "--policy", policy]
            args += ["--out", str(root / name), "--no-recording", "--quiet"]
            assert collect_main(args) == 0
            out[name] = root / name
    (root / "truth").mkdir()
    out["truth"] = hand_lift_truth(list(out.values()), root / "truth")
    return out


def _lift_runs(runs: dict[str, Path]) -> list[str]:
    return [str(runs[f"{p}-orbit-grasp-lift-place"]) for p in ("imsl", "random")]


def _one_line_error(capsys, argv: list[str]) -> str:
    assert main(argv) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def test_score_summary_is_the_lift_table_of_both_policies(runs, tmp_path: Path, capsys) -> None:
    table, rows = tmp_path / "lift.md", tmp_path / "lift.csv"
    argv = ["score", *_lift_runs(runs), "--truth", str(runs["truth"]), "--every", "4", "--quiet"]
    assert main([*argv, "--csv", str(rows), "--summary", str(table)]) == 0
    text = table.read_text()
    assert capsys.readouterr().out.endswith(text)  # printed last, as written
    by_run = {(r["policy"], int(r["actions_executed"])): r for r in csv.DictReader(rows.open())}
    heavy = by_run[("imsl", 8)]["truth_edges_mass_min"]
    assert text.startswith(f"Transitions of mass >= 1 % found, of {heavy} (ground truth ")
    lines = text.splitlines()
    assert lines[2] == (
        "| actions | imsl | random | imsl ORBIT error (rad) | random ORBIT error (rad) |"
    )
    assert lines[3] == "| ---: | --- | --- | ---: | ---: |"
    for line, k in zip(lines[4:], (4, 8), strict=True):
        one = [int(by_run[(p, k)]["found_mass_min"]) for p in ("imsl", "random")]
        err = [float(by_run[(p, k)]["model_error"]) for p in ("imsl", "random")]
        found = " | ".join(f"{n:.1f} ({n}-{n})" for n in one)  # one run each: min = max
        assert line == f"| {k} | {found} | {err[0]:.3f} | {err[1]:.3f} |"


def _score(run_id: str, policy: str, found: list[int], stop: int | None = None) -> RunScore:
    """A scored run with checkpoints every 10 actions: `found` true transitions, error 1 / i."""
    checkpoints = tuple(
        Checkpoint(10 * (i + 1), 1.0 / (i + 1), n, n, n) for i, n in enumerate(found)
    )
    return RunScore(
        run_id=run_id,
        run_dir=run_id,
        policy=policy,
        seed=0,
        object="ARcube",
        actions=("ORBIT",),
        status="complete",
        steps=10 * len(found),
        stop_step=stop,
        truth_dir="truth",
        truth_orbit_edges=64,
        truth_edges=64,
        checkpoints=checkpoints,
        missing=(),
        unknown=(),
    )


def test_summary_means_runs_and_carries_a_stopped_run_forward() -> None:
    scores = [
        _score("a", "imsl", [10, 20, 30]),
        _score("b", "imsl", [20, 40], stop=18),  # stopped by Algorithm 1 after 18 actions
        _score("c", "random", [5, 6, 7]),
    ]
    summary = summarise(scores)
    assert summary.policies == ("imsl", "random") and summary.checkpoints == (10, 20, 30)
    assert [(f.mean, f.low, f.high) for f in summary.found["imsl"]] == [
        (15.0, 10, 20),
        (30.0, 20, 40),
        (35.0, 30, 40),
    ]
    assert summary.error["imsl"][2] == pytest.approx((1 / 3 + 1 / 2) / 2)
    text = summary_markdown(summary)
    assert text.startswith("True transitions found, of 64 (ground truth truth)")
    assert "| 30 | 35.0 (30-40) | 7.0 (7-7) | 0.417 | 0.333 |" in text


def test_summary_refuses_runs_of_two_budgets_or_truths() -> None:
    with pytest.raises(SummaryError, match="run b has no checkpoint at 30 actions"):
        summarise([_score("a", "imsl", [1, 2, 3]), _score("b", "imsl", [1, 2])])
    other = replace(_score("b", "imsl", [1, 2, 3]), truth_dir="elsewhere")
    with pytest.raises(SummaryError, match="scored against elsewhere, truth"):
        summarise([_score("a", "imsl", [1, 2, 3]), other])


def test_summary_of_runs_of_two_budgets_is_one_line_exit_2(runs, tmp_path, capsys) -> None:
    shorter = str(runs["random-orbit"])  # 6 actions against the lift runs' 8, and no stop
    argv = ["score", _lift_runs(runs)[0], shorter, "--truth", str(runs["truth"]), "--quiet"]
    line = _one_line_error(capsys, [*argv, "--every", "4", "--summary", str(tmp_path / "s.md")])
    assert line.startswith("analyze score: error: --summary: run ") and "at 8 actions" in line
    assert not (tmp_path / "s.md").exists()


def _figures(runs: dict[str, Path], out: Path, *names: str, lift: Path | None = None) -> list:
    truth = str(runs["truth"])  # it knows every set's transitions: the truth of all three
    return [
        "figures",
        *(str(runs[n]) for n in names),
        *("--truth", truth, "--lift-truth", str(lift or truth), "--every", "4"),
        *("--out", str(out), "--quiet"),
    ]


ALL = [f"{p}-{a.replace(',', '-')}" for a in SETS for p in ("imsl", "random")]


def test_figures_draws_fig4_over_the_three_action_sets(runs, tmp_path: Path, capsys) -> None:
    assert main(_figures(runs, tmp_path, *ALL)) == 0
    assert "skipped" not in capsys.readouterr().out
    for name in (*FILES.values(), FILE):
        assert (tmp_path / name).stat().st_size > 0
    with Image.open(tmp_path / FILE) as image:
        assert image.format == "PNG" and image.size[0] > 2 * image.size[1]  # panels side by side


def test_figures_without_lift_runs_says_why_in_one_line(runs, tmp_path: Path, capsys) -> None:
    assert main(_figures(runs, tmp_path, *ALL[:4])) == 0
    skipped = [line for line in capsys.readouterr().out.splitlines() if "skipped" in line]
    assert skipped == [
        f"skipped {FILE}: no runs of imsl orbit,grasp,lift,place, random orbit,grasp,lift,place "
        "(it needs imsl and random runs of each set)"
    ]
    assert not (tmp_path / FILE).exists() and (tmp_path / FILES["fig4"]).exists()


def test_figures_with_an_unusable_lift_truth_is_one_line_exit_2(runs, tmp_path, capsys) -> None:
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "summary.json").write_text("{}")  # a folder that says it is a truth, with no tables
    line = _one_line_error(capsys, _figures(runs, tmp_path / "out", *ALL, lift=bad))
    assert line.startswith("analyze figures: error: --lift-truth: ")
