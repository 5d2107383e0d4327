"""The learner explores with LIFT and PLACE: the availability rules, a short real collect whose
experiences hold LIFT and PLACE rows (PLACE only after a lift, rho shapes () and (psi,)), the
held-and-lifted aspect, a resume from a commit while the cube is held or lifted, `analyze score`
on such a run against a lift truth (completeness over the transitions of mass >= 1 %, the ORBIT
error per resting face), and the run's downstream: `learn replay` reproduces it and
docs/data.md's SQL runs on it."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from analyze.__main__ import main as analyze_main
from analyze.sql import query, refresh_views
from atglab.parts import read_table
from bench.place import face_up
from collect.__main__ import main as collect_main
from learn import Learner, LearnerConfig, replay_run
from learn.__main__ import main as learn_main
from learn._actions import LIFTED_TAG, action_spaces, available_actions, check_action_set
from transform.tactile import GraspThresholds, tactile_percept
from use.__main__ import main as use_main
from use.plan import EPISODES, TRACE

FOUR = ("ORBIT", "GRASP", "LIFT", "PLACE")
HELD = "ARtag:0 ARtag:4 | grasp"
LIFTED = f"ARtag:0 ARtag:4 {LIFTED_TAG}"
# Seed 0's imsl run grasps at step 14 (held), lifts at 15 and places at 16, turning a new face up.
STEPS = 18
DATA_MD = Path(__file__).resolve().parents[1] / "docs" / "data.md"


def _squeeze(net_z: float):
    """Both hands squeezing with 15 N along y, their sum `net_z` N vertically (the wrists' load)."""
    left, right = np.array([0.0, 15.0, net_z / 2]), np.array([0.0, -15.0, net_z / 2])
    return tactile_percept(left, right, np.array([1, 0.2, 0.3]), np.array([1, -0.2, 0.3]), GRASP)


GRASP = GraspThresholds()


def test_the_wrists_load_tells_a_lifted_hold_from_one_on_the_floor() -> None:
    on_floor, lifted = _squeeze(-0.2), _squeeze(-9.8)
    assert on_floor.valid and not on_floor.lifted
    assert lifted.lifted and not lifted.valid and lifted.load == pytest.approx(9.8)
    assert not _squeeze(+9.8).lifted  # pushed up, not carrying


def test_availability_follows_the_hold() -> None:
    assert available_actions(FOUR, grasping=False) == ("ORBIT", "GRASP")
    assert available_actions(FOUR, grasping=True) == ("LIFT", "RELEASE")
    assert available_actions(FOUR, grasping=True, lifted=True) == ("PLACE",)
    assert available_actions(("ORBIT", "GRASP"), grasping=True) == ("RELEASE",)
    assert available_actions(("ORBIT",), grasping=False) == ("ORBIT",)


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        (("ORBIT", "LIFT", "PLACE"), "LIFT needs GRASP"),
        (("ORBIT", "GRASP", "PLACE"), "PLACE needs LIFT"),
        (("ORBIT", "GRASP", "LIFT"), "needs PLACE"),
        (("ORBIT", "RELEASE"), "unknown or implied"),
    ],
)
def test_action_sets_refuse_a_lift_without_its_grasp_or_place(actions, message) -> None:
    with pytest.raises(ValueError, match=message):
        check_action_set(actions)


def test_spaces_lift_has_no_parameters_and_place_turns_over_the_whole_circle() -> None:
    spaces = action_spaces()
    assert spaces["LIFT"].dim == 0
    place = spaces["PLACE"]
    assert (place.low, place.high, place.circular) == ((-math.pi,), (math.pi,), False)


@pytest.mark.parametrize("policy", ["imsl", "random"])
def test_learner_selects_place_alone_while_lifted_and_lift_or_release_while_held(policy) -> None:
    learner = Learner(LearnerConfig(policy=policy), actions=FOUR, seed=3)
    held = set()
    for step in range(8):
        sel = learner.select(HELD)
        held.add(sel.action)
        assert sel.rho.shape == (0,)
        learner.update(HELD, sel.action, sel.rho, HELD, step)
    assert held == {"RELEASE", "LIFT"}
    for step in range(8, 16):
        sel = learner.select(LIFTED)  # the aspect alone says lifted
        assert sel.action == "PLACE" and sel.rho.shape == (1,)
        assert -math.pi <= float(sel.rho[0]) <= math.pi
        learner.update(LIFTED, sel.action, sel.rho, "ARtag:4 ARtag:3", step)
    assert learner.select("ARtag:0 ARtag:4").action in ("ORBIT", "GRASP")


def test_a_rare_fresh_outcome_at_the_view_does_not_keep_the_hold_from_lifting() -> None:
    """A held view, orbited before, whose RELEASE was taken 20 times and LIFT 3: one GRASP there
    once went elsewhere (a fresh edge, f = 1). RELEASE is worth what acting at the view is
    expected to be, not that one edge, so LIFT is chosen; with the edge's f as the view's value
    RELEASE won without end, a GRASP/RELEASE loop."""
    learner = Learner(LearnerConfig(), actions=FOUR, seed=3)
    view, elsewhere = "ARtag:0 ARtag:4", "ARtag:0 ARtag:1 ARtag:4"
    rng = np.random.default_rng(0)
    experiences = [(view, "ORBIT", (rng.uniform(-0.3, 0.3),), view) for _ in range(8)]
    for i in range(23):
        grip = rng.uniform((-0.05, -0.04, -0.05), (0.05, 0.04, 0.10))
        experiences.append((view, "GRASP", grip, HELD))
        if i < 20:
            experiences.append((HELD, "RELEASE", (), view))
        else:
            experiences += [(HELD, "LIFT", (), LIFTED), (LIFTED, "PLACE", (0.1 * i,), view)]
    experiences.append((view, "GRASP", np.zeros(3), elsewhere))
    for step, (s, action, rho, s2) in enumerate(experiences):
        learner.update(s, action, np.asarray(rho, float), s2, step)
    assert learner.select(HELD).action == "LIFT"


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("lift") / "run"
    args = ["--actions", "orbit,grasp,lift,place", "--steps", str(STEPS), "--seed", "0"]
    assert collect_main([*args, "--out", str(out), "--no-recording", "--quiet"]) == 0
    return out


def test_collect_logs_lift_and_place_rows_with_their_rho(run: Path) -> None:
    rows = read_table(run, "experiences").to_pylist()
    assert len(rows) == STEPS
    actions = [r["action"] for r in rows]
    assert "LIFT" in actions and "PLACE" in actions
    for i, r in enumerate(rows):
        if r["action"] in ("LIFT", "RELEASE"):
            assert r["rho"] == [] and r["aspect_before"].endswith("| grasp")
        if r["action"] == "LIFT" and r["aspect_after"].endswith(LIFTED_TAG):
            assert rows[i + 1]["action"] == "PLACE"
        if r["action"] == "PLACE":
            assert len(r["rho"]) == 1 and np.isfinite(r["rho"][0])
            assert rows[i - 1]["action"] == "LIFT" and r["aspect_before"].endswith(LIFTED_TAG)
            assert "grasp" not in r["aspect_after"]  # set down and let go


def _first_lift(run: Path) -> int:
    rows = read_table(run, "experiences").to_pylist()
    return next(
        r["step"] for r in rows if r["action"] == "LIFT" and r["aspect_after"].endswith(LIFTED_TAG)
    )


@pytest.mark.slow
@pytest.mark.parametrize("state", ["held", "lifted"])
def test_resume_while_held_or_lifted_equals_uninterrupted(run: Path, tmp_path, state) -> None:
    """A run killed right after the commit that left the cube in the hands (after the GRASP
    before the first LIFT) or in the air (after that LIFT) resumes to the uninterrupted run:
    the checkpoint carries the hold and the lift, and the world goes on from there."""
    lift = _first_lift(run)
    every = lift if state == "held" else lift + 1  # a commit boundary right there
    config = tmp_path / "collect.toml"
    config.write_text(f"commit_every = {every}\n")
    out = tmp_path / "runs" / "run"  # the same folder name, so the same run_id as `run`
    args = ["--actions", "orbit,grasp,lift,place", "--steps", str(STEPS), "--seed", "0"]
    common = [*args, "--out", str(out), "--config", str(config), "--no-recording", "--quiet"]
    assert collect_main(common) == 0
    tables = ("experiences", "poses", "wrenches")
    for table in tables:  # where the commits fall changes nothing
        assert read_table(out, table).equals(read_table(run, table))
    last = read_table(out, "experiences").to_pylist()[every - 1]
    assert last["action"] == ("GRASP" if state == "held" else "LIFT")
    manifest_path = out / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    manifest.update(segments=1, steps_committed=every, status="interrupted")
    manifest_path.write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    assert collect_main([*common, "--resume"]) == 0
    for table in tables:
        assert read_table(out, table).equals(read_table(run, table))


def test_learn_replay_reproduces_a_lift_run(run: Path) -> None:
    replay_run(run, "meanvar", check=True)  # the run's own reward: every logged reward and value


def _last_pose_faces(run: Path) -> dict[int, int]:
    """The face on top at the end of each step, from the poses table (simulator truth)."""
    last: dict[int, dict] = {}
    for row in read_table(run, "poses").to_pylist():
        if row["step"] not in last or row["sim_time"] >= last[row["step"]]["sim_time"]:
            last[row["step"]] = row
    return {step: face_up(np.array(row["object_quat"])) for step, row in last.items()}


def test_the_documented_sql_runs_on_a_lift_run(run: Path, tmp_path: Path) -> None:
    """Every SQL example of docs/data.md runs; the face-change one counts what bench.place's
    face_up finds in the poses."""
    db = tmp_path / "atg.duckdb"
    refresh_views(db, run.parent)
    blocks = re.findall(r"```sql\n(.*?)```", DATA_MD.read_text(), re.S)
    results = [query(sql, db) for sql in blocks]
    assert all(r.num_rows > 0 for r in results)
    (faces,) = [r for sql, r in zip(blocks, results, strict=True) if "'PLACE'" in sql]
    up = _last_pose_faces(run)
    places = [r for r in read_table(run, "experiences").to_pylist() if r["action"] == "PLACE"]
    changed = [r for r in places if up[r["step"]] != up[r["step"] - 3]]
    assert changed  # the fixture's run turns a face up
    assert faces.to_pylist() == [
        {
            "run_id": run.name,
            "places": len(places),
            "face_changed": len(changed),
            "new_top": [up[r["step"]] for r in changed],
            "psi": [round(r["rho"][0], 2) for r in changed],
        }
    ]


def test_score_a_lift_run_against_the_lift_truth(
    run: Path, tmp_path: Path, capsys, hand_lift_truth
) -> None:
    hand_lift_truth([run], tmp_path / "truth")
    csv_path = tmp_path / "score.csv"
    assert (
        analyze_main(
            [
                "score",
                str(run),
                "--truth",
                str(tmp_path / "truth"),
                "--quiet",
                "--csv",
                str(csv_path),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    made = len(
        {
            (r["aspect_before"], r["action"], r["aspect_after"])
            for r in read_table(run, "experiences").to_pylist()
        }
    )
    heavy = (made + 1) // 2
    assert f"Transitions of mass >= 1 % found ({heavy} in the truth)" in out
    assert f"| {STEPS} | {heavy} of {heavy} |" in out
    assert "| +z |" in out  # the ORBIT error of the one face
    last = csv_path.read_text().splitlines()[-1].split(",")
    assert last[-2:] == [str(heavy), str(heavy)]


def test_report_a_lift_run_against_the_lift_truth(run: Path, tmp_path: Path, hand_lift_truth):
    # The page scores against the truth of the run's own action set, as `analyze score` does.
    truth = hand_lift_truth([run], tmp_path / "truth")
    out = tmp_path / "page"
    argv = ["report", str(run), "--truth", str(truth), "--out", str(out), "--quiet"]
    assert analyze_main(argv) == 0
    page = (out / "index.html").read_text()
    made = {
        (r["aspect_before"], r["action"], r["aspect_after"])
        for r in read_table(run, "experiences").to_pylist()
    }
    heavy = (len(made) + 1) // 2
    assert "<th>of mass &gt;= 1 % found</th>" in page
    assert f"<td>{heavy} of {heavy}</td>" in page
    assert "<td class=l>+z</td>" in page  # the ORBIT error of the one face
    assert "<td>no</td>" not in page  # every learned edge, LIFT and PLACE too, is in the truth


def test_plan_takes_lift_and_place_and_goals_on_top_with_the_runs_library(
    run: Path, tmp_path: Path
) -> None:
    """`use plan --actions orbit,grasp,lift,place` on the run's library: tag 0 on top is an
    aspect of the model (the run's PLACE turned it up), the planner plans from the simulator's
    views, and the same command gives the same decisions."""
    models = tmp_path / "models"
    assert learn_main(["library", str(run), "--out", str(models)]) == 0
    traces = []
    for k in range(2):
        out = tmp_path / f"plan{k}"
        args = ["plan", "--models", str(models), "--goal", "top=0", "--episodes", "2"]
        args += ["--actions", "orbit,grasp,lift,place", "--budget", "4", "--out", str(out)]
        args += ["--quiet", "--no-recording", "--db", str(tmp_path / "atg.duckdb")]
        assert use_main(args) == 0
        episodes = read_table(out, "episodes", schema=EPISODES).to_pylist()
        trace = read_table(out, "plan_trace", schema=TRACE).to_pylist()
        assert len(trace) == sum(e["actions"] for e in episodes) and all(
            r["success_p"] is not None for r in trace
        )
        traces.append(trace)
    assert traces[0] == traces[1]
