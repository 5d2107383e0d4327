"""lab completeness: true transitions a run found within its budget, rare holds set apart."""

from lab.completeness import found


def test_found_counts_true_transitions_within_the_budget_and_sets_rare_holds_apart():
    truth = [("A", "ORBIT", "B"), ("A", "GRASP", "A"), ("B", "GRASP", "B | grasp")]
    rare = {("B", "GRASP", "B | grasp")}
    rows = [
        {"step": 0, "aspect_before": "A", "action": "ORBIT", "aspect_after": "B"},
        {"step": 1, "aspect_before": "B", "action": "GRASP", "aspect_after": "B | grasp"},
        {"step": 2, "aspect_before": "B", "action": "ORBIT", "aspect_after": "C"},  # not true
        {"step": 3, "aspect_before": "A", "action": "GRASP", "aspect_after": "A"},  # too late
    ]
    got = found("r", rows, truth, rare, steps=3)
    assert (got.found, got.common_found, got.missed_common) == (2, 1, (("A", "GRASP", "A"),))
    assert found("r", rows, truth, rare, steps=4).missed_common == ()


def test_completeness_names_a_missing_ground_truth(tmp_path, capsys):
    from lab.__main__ import main

    assert main(["completeness", str(tmp_path), "--truth", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "none" in err
