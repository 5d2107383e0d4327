"""The published numbers are the committed results files' (docs/results/, written by
docs/results/regenerate.sh), to the printed digit: README.md's headline table and sentence, and
docs/results.md's Results section. No simulation: the files are read as they are.

Each check reads a number where the document prints it (a table cell or a phrase) and formats
the committed value with as many decimals as the document prints."""

from __future__ import annotations

import csv
import json
import re
import statistics
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
ROOTS = (0, 1)
NUMBER = r"-?\d+(?:\.\d+)?"


def section(text: str, heading: str) -> str:
    """The text from `heading` to the next heading of the same or a higher level."""
    level = heading.split(" ")[0]
    start = text.index(heading + "\n")
    stop = re.compile(rf"^#{{1,{len(level)}}} ", re.M).search(text, start + len(heading))
    return text[start : stop.start() if stop else len(text)]


def tables(text: str, header_start: str) -> list[list[list[str]]]:
    """The body rows (cells stripped) of every Markdown table whose header starts so."""
    lines = text.splitlines()
    found = []
    for i, line in enumerate(lines):
        if line.startswith(header_start):
            rows = []
            for row in lines[i + 2 :]:
                if not row.startswith("|"):
                    break
                rows.append([c.strip() for c in re.split(r"(?<!\\)\|", row)[1:-1]])
            found.append(rows)
    assert found, f"no table with a header starting {header_start!r}"
    return found


def table(text: str, header_start: str) -> list[list[str]]:
    """The body rows of the first Markdown table whose header starts so."""
    return tables(text, header_start)[0]


def like(printed: str, value: float) -> str:
    """`value` printed with as many decimals as `printed` has."""
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    return f"{value:.{decimals}f}"


def assert_printed(printed: str, value: float, what: str) -> None:
    assert printed == like(printed, value), f"{what}: README {printed}, results file {value!r}"


def prose(text: str) -> str:
    """`text` with every run of white space one blank: phrases broken across lines read whole."""
    return " ".join(text.split())


def find(pattern: str, text: str) -> tuple[str, ...]:
    match = re.search(pattern, text, re.S)
    assert match, f"README no longer says {pattern!r}"
    return match.groups()


def read_csv(name: str) -> list[dict[str, str]]:
    with open(RESULTS / name, newline="") as f:
        return list(csv.DictReader(f))


def by_actions(name: str) -> dict[int, dict[str, float]]:
    return {
        int(r["actions"]): {k: float(v) for k, v in r.items() if v != ""} for r in read_csv(name)
    }


def p_values(name: str) -> dict[int, str]:
    """The p-value column of a committed Table I (Markdown), as printed."""
    rows = table((RESULTS / name).read_text(), "| \\|A\\| | p-value")
    return {int(r[0]): r[1] for r in rows}


@pytest.fixture(scope="module")
def results() -> str:
    return section((ROOT / "docs" / "results.md").read_text(), "## Results")


@pytest.fixture(scope="module")
def headline() -> str:
    return section((ROOT / "README.md").read_text(), "## Results")


@pytest.fixture(scope="module")
def orbit() -> dict[int, dict[int, dict[str, float]]]:
    return {r: by_actions(f"orbit_table_root{r}.csv") for r in ROOTS}


@pytest.fixture(scope="module")
def metrics() -> dict[int, dict]:
    return {r: json.loads((RESULTS / f"orbit_metrics_root{r}.json").read_text()) for r in ROOTS}


def target(results: str, start: str) -> list[str]:
    rows = [r for t in tables(results, "| target |") for r in t if r[0].startswith(start)]
    assert len(rows) == 1, f"README's target table has no single row starting {start!r}"
    return rows[0]


def test_table_i_rows(results, orbit):
    rows = table(results, "| \\|A\\| | root 0: p")
    assert [int(r[0]) for r in rows] == sorted(orbit[0])
    for r in ROOTS:
        printed_p = p_values(f"orbit_table_root{r}.md")
        for row in rows:
            k = int(row[0])
            p, imsl, rand = row[1 + 3 * r : 4 + 3 * r]
            assert p == printed_p[k], f"root {r}, {k} actions: p"
            for cell, policy in ((imsl, "imsl"), (rand, "random")):
                mean, std = cell.split(" +/- ")
                assert_printed(mean, orbit[r][k][f"{policy}_mean"], f"root {r} {k} {policy}")
                assert_printed(std, orbit[r][k][f"{policy}_std"], f"root {r} {k} {policy} std")


def test_forward_model_table(results, orbit):
    rows = table(results, "| \\|A\\| | root 0: imsl, predictive")
    columns = [
        (r, policy, score)
        for score in ("orbit_student_ll", "orbit_ll")
        for r in ROOTS
        for policy in ("imsl", "random")
    ]
    for row in rows:
        k = int(row[0])
        for cell, (r, policy, score) in zip(row[1:], columns, strict=True):
            assert_printed(cell, orbit[r][k][f"{policy}_{score}"], f"root {r} {k} {policy} {score}")


def test_sample_efficiency_target(results, orbit, metrics):
    row = target(results, "ORBIT: imsl reaches random's 500-action error")
    for r in ROOTS:
        efficiency = metrics[r]["sample_efficiency"]
        at, imsl, rand, per_action, ratio, lo, hi = find(
            rf"at the (\d+) checkpoint \(({NUMBER}) vs ({NUMBER})\); per action at (\d+): "
            rf"({NUMBER}),[^\[]*\[({NUMBER}), ({NUMBER})\]",
            row[1 + r],
        )
        assert int(at) == efficiency["imsl_actions_to_match"]
        assert_printed(imsl, orbit[r][int(at)]["imsl_mean"], f"root {r} imsl at the match")
        assert_printed(rand, orbit[r][500]["random_mean"], f"root {r} random at 500")
        assert int(per_action) == efficiency["imsl_actions_to_match_per_action"]
        assert_printed(ratio, efficiency["ratio"], f"root {r} ratio")
        assert_printed(lo, efficiency["ratio_ci95"][0], f"root {r} interval")
        assert_printed(hi, efficiency["ratio_ci95"][1], f"root {r} interval")


def test_error_and_p_targets(results, orbit):
    error = target(results, "ORBIT: imsl error at 500")
    p = target(results, "ORBIT: p < 0.05")
    for r in ROOTS:
        mean, std = find(rf"({NUMBER}) \+/- ({NUMBER})", error[1 + r])
        assert_printed(mean, orbit[r][500]["imsl_mean"], f"root {r} error at 500")
        assert_printed(std, orbit[r][500]["imsl_std"], f"root {r} std at 500")
        (largest,) = find(rf"largest ({NUMBER})", p[1 + r])
        later = max(v["p_value"] for k, v in orbit[r].items() if k >= 150)
        assert_printed(largest, later, f"root {r} largest p from 150")


def test_forward_model_target(results, orbit):
    row = target(results, "Forward model:")
    for r in ROOTS:
        pred, pred_rand, plug, plug_rand = find(
            rf"predictive ({NUMBER}) against ({NUMBER}) \(plug-in ({NUMBER}) against ({NUMBER})\)",
            row[1 + r],
        )
        assert_printed(pred, orbit[r][250]["imsl_orbit_student_ll"], f"root {r}")
        assert_printed(pred_rand, orbit[r][500]["random_orbit_student_ll"], f"root {r}")
        assert_printed(plug, orbit[r][250]["imsl_orbit_ll"], f"root {r}")
        assert_printed(plug_rand, orbit[r][500]["random_orbit_ll"], f"root {r}")


def test_stop_target(results, metrics):
    row = target(results, "Algorithm 1 stops by itself")
    for r in ROOTS:
        stop = metrics[r]["stop"]
        steps = [s for s in stop["stop_steps"] if s is not None]
        stopped, trials, first, last = find(r"(\d+) of (\d+) \((?:at )?(\d+)-(\d+)", row[1 + r])
        assert (int(stopped), int(trials)) == (stop["stopped"], stop["trials"])
        assert (int(first), int(last)) == (min(steps), max(steps))
        (median,) = find(rf"median ({NUMBER})", row[1 + r])
        assert float(median) == statistics.median(steps)
        lo, hi = find(rf"({NUMBER})-({NUMBER})$", row[1 + r])
        assert_printed(lo, min(stop["error_at_stop"]), f"root {r} error at the stop")
        assert_printed(hi, max(stop["error_at_stop"]), f"root {r} error at the stop")


def completeness() -> dict[tuple[int, str], list[dict[str, str]]]:
    """The committed completeness rows by (root seed, policy), from their run names gR-POLICY-."""
    rows: dict[tuple[int, str], list[dict[str, str]]] = {}
    for row in read_csv("orbit_grasp_completeness.csv"):
        match = re.match(r"g(\d+)-(imsl|random)-", row["run"])
        assert match, f"orbit_grasp_completeness.csv: run {row['run']} is not gR-POLICY-..."
        rows.setdefault((int(match[1]), match[2]), []).append(row)
    return rows


def test_orbit_grasp_completeness(results):
    runs = completeness()
    row = target(results, "ORBIT+GRASP: every true transition")
    for r in ROOTS:
        imsl, rand = runs[r, "imsl"], runs[r, "random"]
        cell = row[1 + r]
        complete, lo, hi, truth = find(r"(\d+) of 10: (\d+)-(\d+) of (?:the )?(\d+)", cell)
        assert int(complete) == sum(x["found"] == x["truth"] for x in imsl)
        assert (int(lo), int(hi)) == (
            min(int(x["found"]) for x in imsl),
            max(int(x["found"]) for x in imsl),
        )
        assert {int(truth)} == {int(x["truth"]) for x in imsl}
        (common,) = find(r"\*\*(\d+) of 10\*\*", cell)
        assert int(common) == sum(x["common_found"] == x["common"] for x in imsl)
        rlo, rhi, rcommon = find(r"random (\d+)-(\d+)(?: of \d+)?, (\d+) of 10", cell)
        assert (int(rlo), int(rhi)) == (
            min(int(x["found"]) for x in rand),
            max(int(x["found"]) for x in rand),
        )
        assert int(rcommon) == sum(x["common_found"] == x["common"] for x in rand)
    imsl0, imsl1, rand0, rand1 = find(
        r"within 400 actions in \*\*(\d+) and (\d+) of 10 imsl runs\*\* "
        r"\(random: (\d+) and (\d+)\)",
        prose(results),
    )
    cases = ((0, "imsl"), (1, "imsl"), (0, "random"), (1, "random"))
    for (r, policy), n in zip(cases, (imsl0, imsl1, rand0, rand1), strict=True):
        assert int(n) == sum(x["common_found"] == x["common"] for x in runs[r, policy])


def test_orbit_grasp_tables(results):
    text = find(r"(ORBIT model error at 400 is .*?within 400\.)", prose(results))[0]
    imsl = re.findall(rf"({NUMBER}) \+/- ({NUMBER})", text)
    p = find(rf"\(p = ({NUMBER}) and ({NUMBER})\)", text)
    ratios = re.findall(rf"({NUMBER}) \[({NUMBER}), ({NUMBER})\]", text)
    for r in ROOTS:
        row = by_actions(f"orbit_grasp_table_root{r}.csv")[400]
        efficiency = json.loads((RESULTS / f"orbit_grasp_metrics_root{r}.json").read_text())[
            "sample_efficiency"
        ]
        for (mean, std), policy in ((imsl[r], "imsl"), (imsl[2 + r], "random")):
            assert_printed(mean, row[f"{policy}_mean"], f"ORBIT+GRASP root {r} {policy}")
            assert_printed(std, row[f"{policy}_std"], f"ORBIT+GRASP root {r} {policy} std")
        assert_printed(p[r], row["p_value"], f"ORBIT+GRASP root {r} p")
        ratio, lo, hi = ratios[r]
        assert_printed(ratio, efficiency["ratio"], f"ORBIT+GRASP root {r} ratio")
        assert_printed(lo, efficiency["ratio_ci95"][0], f"ORBIT+GRASP root {r} interval")
        assert_printed(hi, efficiency["ratio_ci95"][1], f"ORBIT+GRASP root {r} interval")


def test_readme_headline_table(headline, orbit):
    rows = table(headline, "| \\|A\\| | paper: proposed")
    paper = {int(r["actions"]): r for r in read_csv("paper_table_i.csv")}
    for row in rows:
        k = int(row[0])
        assert row[1:3] == [
            f"{paper[k]['proposed_mean']} +/- {paper[k]['proposed_std']}",
            f"{paper[k]['random_mean']} +/- {paper[k]['random_std']}",
        ], f"{k} actions: the paper's columns"
        for r in ROOTS:
            for cell, policy in zip(row[3 + 2 * r : 5 + 2 * r], ("imsl", "random"), strict=True):
                mean, std = cell.split(" +/- ")
                assert_printed(mean, orbit[r][k][f"{policy}_mean"], f"root {r} {k} {policy}")
                assert_printed(std, orbit[r][k][f"{policy}_std"], f"root {r} {k} {policy} std")


def test_readme_headline_sentence(headline, metrics):
    text = prose(headline)
    a0, a1, x0, x1 = find(
        rf"random's 500-action error in (\d+) and (\d+) actions \(({NUMBER})x and ({NUMBER})x",
        text,
    )
    for r, actions, ratio in ((0, a0, x0), (1, a1, x1)):
        efficiency = metrics[r]["sample_efficiency"]
        assert int(actions) == efficiency["imsl_actions_to_match_per_action"], f"root {r}"
        assert_printed(ratio, efficiency["ratio"], f"root {r} ratio")
    stopped, trials = find(r"in (\d+) of (\d+) trials", text)
    assert int(stopped) == sum(metrics[r]["stop"]["stopped"] for r in ROOTS)
    assert int(trials) == sum(metrics[r]["stop"]["trials"] for r in ROOTS)
    pct, episodes = find(rf"in ({NUMBER}) % of (\d+) episodes", text)
    value, _, n, _, _ = rate(identify_rows()["0-9"]["accuracy"])
    assert (pct, int(episodes)) == (like(pct, 100 * value), n)


def test_results_md_quotes_the_root0_table():
    published = table((ROOT / "docs" / "results.md").read_text(), "| \\|A\\| | p-value")
    assert published == table((RESULTS / "orbit_table_root0.md").read_text(), "| \\|A\\| | p-value")


RATE = r"(\d+(?:\.\d+)?) % \((\d+)/(\d+); (\d+(?:\.\d+)?)-(\d+(?:\.\d+)?) %\)"


def identify_rows() -> dict[str, dict[str, str]]:
    """docs/results/identify_seeds.md by identify seed ('0'..'9', and '0-9' pooled)."""
    text = (RESULTS / "identify_seeds.md").read_text()
    header = next(line for line in text.splitlines() if line.startswith("| identify seed"))
    names = [c.strip() for c in header.strip("|").split("|")]
    rows = table(text, "| identify seed")
    return {row[0]: dict(zip(names, row, strict=True)) for row in rows}


def rate(cell: str) -> tuple[float, int, int, float, float]:
    """'0.962 (481/500; 0.941-0.976)' as (rate, k, n, low, high)."""
    r, k, n, lo, hi = find(rf"({NUMBER}) \((\d+)/(\d+); ({NUMBER})-({NUMBER})\)", cell)
    return float(r), int(k), int(n), float(lo), float(hi)


def assert_rate(printed: tuple[str, ...], cell: str, what: str) -> None:
    """README's 'P % (k/n; L-H %)' against the file's rate cell."""
    value, k, n, lo, hi = rate(cell)
    assert (int(printed[1]), int(printed[2])) == (k, n), what
    for shown, v in zip((printed[0], printed[3], printed[4]), (value, lo, hi), strict=True):
        assert_printed(shown, 100 * v, what)


def per_seed(text: str) -> list[int]:
    return [int(x) for x in re.findall(r"\d+", text)]


def test_identification_targets(results):
    rows = identify_rows()
    seeds = [str(s) for s in range(10)]
    accuracy = target(results, "accuracy >= 95 %")[1]
    assert_rate(find(rf"\*\*{RATE}\*\*", accuracy), rows["0-9"]["accuracy"], "accuracy")
    first, second = find(r"\*\*: ([\d, ]+) % on seeds 0-4, ([\d, ]+) % on seeds 5-9", accuracy)
    assert per_seed(first + "," + second) == [
        round(100 * rate(rows[s]["accuracy"])[0]) for s in seeds
    ]

    versus = target(results, "infogain in <= half")[1]
    lo, hi, random_median = find(r"median (\d+)-(\d+) vs (\d+)", versus)
    medians = [float(rows[s]["median actions"]) for s in seeds]
    assert (float(lo), float(hi)) == (min(medians), max(medians))
    for s in ("1", "3"):
        ours, theirs = find(rf"(\d+) % vs (\d+) % \(seed {s}\)", versus)
        assert int(ours) == round(100 * rate(rows[s]["accuracy"])[0])
        assert int(theirs) == round(100 * rate(rows[s]["random policy"])[0])
        assert float(random_median) == float(rows[s]["random: median actions"])

    pairs = target(results, "look-alike pairs")[1]
    (alike,) = find(r"the tag look-alikes (\d+/\d+) each", pairs)
    assert rows["0-9"]["ARcube-mirror"] == rows["0-9"]["ARcube-sparse"] == alike
    found = find(r"the ARcube (\d+/\d+), the ARslab (\d+/\d+), the ARbox (\d+/\d+)", pairs)
    assert found == (rows["0-9"]["ARcube"], rows["0-9"]["ARslab"], rows["0-9"]["ARbox"])

    box_pair = target(results, "box pair told apart")[1]
    (counts,) = find(r"([\d, ]+) of 20 on seeds 0-4", box_pair)
    assert per_seed(counts) == [rate(rows[s]["box pair, ORBIT only"])[1] for s in seeds[:5]]
    printed = find(r"(\d+) % \((\d+)/(\d+); (\d+)-(\d+) %\)", box_pair)
    assert_rate(printed, rows["0-9"]["box pair, ORBIT only"], "box pair")

    swaps = target(results, "swaps flagged within 3")[1]
    first, second = find(r"swaps ([\d, ]+) of 30 on seeds 0-4, ([\d, ]+) on seeds 5-9", swaps)
    assert per_seed(first + "," + second) == [rate(rows[s]["swaps within 3"])[1] for s in seeds]
    assert_rate(find(rf"\*\*{RATE}\*\*", swaps), rows["0-9"]["swaps within 3"], "swaps")
    k, n, pct, lo, hi = find(
        rf"false alarms (\d+)/(\d+) \(({NUMBER}) %; ({NUMBER})-({NUMBER}) %\)", swaps
    )
    assert_rate((pct, k, n, lo, hi), rows["0-9"]["false alarms"], "false alarms")
    (after_correct,) = find(r"(\d+) after a correct decision", swaps)
    assert int(after_correct) == int(rows["0-9"]["after correct"].split("/")[0])


def test_ring_widths(results):
    header = "| object | runs | from the poses"
    rows = table((RESULTS / "ring_widths_10run.md").read_text(), header)
    assert table((ROOT / "docs" / "objects.md").read_text(), header) == rows
    rms = [float(r[5]) for r in rows if r[5]]
    lo, hi = find(rf"their rms error is ({NUMBER})-({NUMBER}) deg", prose(results))
    assert_printed(lo, min(rms), "ring width rms")
    assert_printed(hi, max(rms), "ring width rms")


def test_objects_md_quotes_the_ground_truth_tables():
    committed = (ROOT / "docs" / "img" / "objects" / "objects.md").read_text()
    published = (ROOT / "docs" / "objects.md").read_text()
    for header in ("| object | visual aspects", "| object | ORBIT edges shared"):
        assert table(published, header) == table(committed, header), header


def test_objects_md_quotes_the_identification_table():
    header = "| identify seed"
    published = table((ROOT / "docs" / "objects.md").read_text(), header)
    assert published == table((RESULTS / "identify_seeds.md").read_text(), header)


LIFT_HEADER = "| actions | imsl | random |"


def test_the_lift_tables_are_the_lift_steps() -> None:
    """docs/learner.md's ten-trial lift tables, root seed 0 then 1, are the `lift` step's."""
    published = tables((ROOT / "docs" / "learner.md").read_text(), LIFT_HEADER)
    assert published == [
        table((RESULTS / f"lift_trials_root{r}.md").read_text(), LIFT_HEADER) for r in ROOTS
    ]


def test_learner_md_quotes_the_offline_lift_table() -> None:
    """docs/learner.md's offline lift world table is the `lift` step's lift_offline.md."""
    header = "| policy | found @500 |"
    published = table((ROOT / "docs" / "learner.md").read_text(), header)
    assert published == table((RESULTS / "lift_offline.md").read_text(), header)


def test_planning_md_quotes_the_turn_table() -> None:
    """docs/planning.md's table of plans that turn the cube over is the `turn` step's."""
    header = "| root seed | goal "  # the surprise table's header starts "| root seed | goals"
    published = table((ROOT / "docs" / "planning.md").read_text(), header)
    assert published == table((RESULTS / "plan_turn.md").read_text(), header)


def test_planning_md_quotes_the_surprise_tables() -> None:
    """docs/planning.md's surprise table is the `surprise` step's, and its target table quotes
    that table's pooled rows (both root seeds, every goal)."""
    header = "| root seed | goals | disturbance"
    step = table((RESULTS / "plan_surprise.md").read_text(), header)
    text = (ROOT / "docs" / "planning.md").read_text()
    assert table(text, header) == step
    pooled = {r[2]: r for r in step if r[:2] == ["both", "all"]}
    names = {
        "swap for the look-alike, before the first action": "swap:ARcube-mirror@0",
        "swap for the look-alike, after the first action": "swap:ARcube-mirror@1",
        "nudge, before the first action": "nudge@0",
        "nudge, after the first action": "nudge@1",
    }
    target = table(text, "| disturbance | with the correction | without it | met |")
    assert [(names[r[0]], r[1], r[2]) for r in target] == [
        (d, pooled[d][5], pooled[d][4]) for d in (names[r[0]] for r in target)
    ]


def test_planning_md_quotes_the_per_goal_table() -> None:
    """docs/planning.md's per-goal table is plan_budget_goals.csv's 500-action imsl-learned,
    oracle and random-actions rows."""
    cells = {
        (r["policy"], r["learning_budget"], r["root_seed"], r["goal"]): r
        for r in read_csv("plan_budget_goals.csv")
    }
    published = table((ROOT / "docs" / "planning.md").read_text(), "| goal | root 0: imsl-learned")
    assert published, "no per-goal rows"
    for row in published:
        goal = row[0].strip("`")
        expected = [row[0]]
        for root in ("0", "1"):
            for key in (("imsl", "500"), ("truth", "0"), ("actions", "0")):
                r = cells[(*key, root, goal)]
                expected.append(f"{r['successes']}/{r['episodes']}, {float(r['mean_actions']):.2f}")
        assert row == expected


def budget_rows() -> list[list[str]]:
    """docs/planning.md's learning-budget table as docs/results/plan_budget.csv gives it."""
    names = {
        "imsl": "imsl-learned",
        "random": "random-learned",
        "truth": "ground truth (oracle)",
        "actions": "random actions",
    }
    cells: dict[tuple[str, str], dict[str, dict[str, str]]] = {}
    for r in read_csv("plan_budget.csv"):
        cells.setdefault((r["policy"], r["learning_budget"]), {})[r["root_seed"]] = r

    def pair(lo_hi: str) -> str:
        return ", ".join(f"{float(v):.2f}" for v in lo_hi.split())

    rows = []
    for (policy, budget), by_root in cells.items():
        cols = [names[policy], "-" if policy in ("truth", "actions") else budget]
        for root in ("0", "1"):
            r = by_root[root]
            cols.append(f"{r['successes']}/{r['episodes']}, {float(r['mean_actions']):.2f}")
        r = by_root["all"]
        cols.append(f"{r['successes']}/{r['episodes']} [{pair(r['success_ci'])}]")
        cols.append(f"{float(r['mean_actions']):.2f} [{pair(r['mean_actions_ci'])}]")
        rows.append(cols)
    return rows


def test_planning_md_quotes_the_budget_table() -> None:
    """docs/planning.md's planning-against-the-learning-budget table is the `plan` step's."""
    header = "| library | actions a run | root 0: success, mean actions"
    assert table((ROOT / "docs" / "planning.md").read_text(), header) == budget_rows()


@pytest.mark.parametrize(
    ("printed", "changed", "check"),
    [
        (
            "| 100 | 1.1e-08 | 0.497 +/- 0.057",
            "| 100 | 1.1e-08 | 0.498 +/- 0.057",
            test_table_i_rows,
        ),
        ("per action at 276: 1.81", "per action at 276: 1.82", test_sample_efficiency_target),
        ("largest 0.00065", "largest 0.00064", test_error_and_p_targets),
        ("**95.2 % (476/500", "**95.3 % (476/500", test_identification_targets),
        ("| 200 | 0.2701 +/- 0.0630", "| 200 | 0.2702 +/- 0.0630", test_readme_headline_table),
        ("0.161 +/- 0.037 | 0.343", "0.161 +/- 0.038 | 0.343", test_readme_headline_table),
        ("(1.81x and 1.79x", "(1.81x and 1.78x", test_readme_headline_sentence),
        ("in 20 of 20 trials", "in 19 of 20 trials", test_readme_headline_sentence),
    ],
)
def test_a_changed_number_fails(results, headline, orbit, metrics, printed, changed, check):
    """The probe: a document with one number changed no longer passes its check."""
    names = check.__code__.co_varnames[: check.__code__.co_argcount]
    text = "headline" if "headline" in names else "results"
    original = {"results": results, "headline": headline}[text]
    assert printed in original
    arguments = {"results": results, "headline": headline, "orbit": orbit, "metrics": metrics}
    arguments[text] = original.replace(printed, changed)
    with pytest.raises(AssertionError):
        check(**{name: arguments[name] for name in names})


def test_objects_md_quotes_the_lift_identification_table() -> None:
    """docs/objects.md's LIFT and PLACE table is the `lift_identify` step's, and its sentence
    quotes that table's counts."""
    header = "| policy, actions"
    step = table((RESULTS / "identify_lift.md").read_text(), header)
    text = (ROOT / "docs" / "objects.md").read_text()
    assert table(text, header) == step
    rows = {r[0]: r for r in step}
    lift, og = rows["infogain, orbit,grasp,lift,place"], rows["infogain, orbit,grasp"]
    k_lift, n = re.search(r"\((\d+)/(\d+);", lift[1]).groups()  # type: ignore[union-attr]
    k_og = re.search(r"\((\d+)/\d+;", og[1]).group(1)  # type: ignore[union-attr]
    words = " ".join(text.split())
    assert f"the lift set names {k_lift} of {n} against {k_og} of {n}" in words
    assert f"is named in {lift[6].replace('/', ' of ')} once" in words
