"""Planning with the learned ATG: goals, the value-iteration planner on a hand-made graph, and
real episodes on the simulator through `python -m use plan`."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
import rerun as rr

from atglab.objects import get_object
from atglab.parts import read_table
from collect.config import LiftConfig
from learn.__main__ import main as learn_main
from learn.forward import ModelEdge
from learn.library import load_library
from use.__main__ import main as use_main
from use.belief import Library
from use.goals import GoalError, parse_goal
from use.plan import EPISODES, TRACE, wilson
from use.plan_episode import episode_seeds, same_turns
from use.plan_recording import _CURRENT, _ON_PATH, ACTION_LOG, CAMERA, GRAPH, PATH, STEPS
from use.planner import Planner, PlannerConfig, edge_means, with_release

CUBE = get_object("ARcube")
A, B, G = "ARtag:0 ARtag:4", "ARtag:1 ARtag:4", "ARtag:2 ARtag:4"
ZERO = (0.0, 0.0, 0.0)
GRASP_SIGMA = tuple(float(v) for v in (1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-4))


def test_goals_parse_into_predicates_over_aspects() -> None:
    tag = parse_goal("tag=2", CUBE)
    assert tag.holds(G) and tag.holds("ARtag:1 ARtag:2 ARtag:4 | grasp")
    assert not tag.holds(B) and not tag.holds("?") and not tag.holds("-")
    single = parse_goal("held-single-face", CUBE)
    assert single.holds("ARtag:0 ARtag:4 | grasp")
    assert not single.holds("ARtag:0 ARtag:1 ARtag:4 | grasp") and not single.holds(A)
    assert parse_goal("single-face", CUBE).holds(A)
    assert not parse_goal("single-face", CUBE).holds("ARtag:0 ARtag:4 | grasp")
    both = parse_goal("held & tag=2", CUBE)
    assert both.holds("ARtag:2 ARtag:4 | grasp") and not both.holds(G)
    exact = parse_goal("aspect=ARtag:0 ARtag:4", CUBE)
    assert exact.holds(A) and not exact.holds("ARtag:0 ARtag:4 | grasp")
    # On top: the last tag of a resting view (perception's order), never while held or lifted.
    top = parse_goal("top=2", CUBE)
    assert top.holds("ARtag:4 ARtag:2") and top.holds("ARtag:0 ARtag:4 ARtag:2")
    assert not top.holds(G) and not top.holds("ARtag:2")
    for held in ("grasp", "grasp lifted"):
        assert not top.holds(f"ARtag:4 ARtag:2 | {held}")
    assert parse_goal("held", CUBE).holds("ARtag:4 | grasp lifted")
    # The sparse cube's bare sides: its only side tags are 0 and 2.
    assert parse_goal("single-face", get_object("ARcube-sparse")).side_tags == {0, 2}


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("tag=9", "has no tag '9'"),
        ("tag", "is not a term"),
        ("top=7", "has no tag '7'"),
        ("top", "is not a term"),
        ("held=1", "is not a term"),
        ("flying", "is not a term"),
        ("aspect=ARtag:0 blob", "is not an aspect"),
        ("aspect=ARtag:7 ARtag:4", "has no tag 7"),
        ("held & ", "is not a term"),
    ],
)
def test_a_bad_goal_names_itself(text: str, says: str) -> None:
    with pytest.raises(GoalError, match=says) as info:
        parse_goal(text, CUBE)
    assert repr(text) in str(info.value) and "\n" not in str(info.value)


def _hand_library() -> Library:
    """A -GRASP-> G or A (even odds), A -ORBIT-> B, B -ORBIT-> G; nothing else learned."""
    edges = (
        ModelEdge(A, "GRASP", G, 2, ZERO, GRASP_SIGMA),
        ModelEdge(A, "GRASP", A, 2, ZERO, GRASP_SIGMA),
        ModelEdge(A, "ORBIT", B, 5, (1.0,), (0.01,)),
        ModelEdge(B, "ORBIT", G, 5, (1.0,), (0.01,)),
    )
    return Library.build({"ARcube": ((A, B, G), edges)})


def test_the_planner_matches_the_hand_computed_success_probabilities() -> None:
    lib = _hand_library()
    assert lib.vocab == (A, B, G, "?")
    cands = with_release(edge_means(lib.out[0][(A, "GRASP")] + lib.out[0][(A, "ORBIT")], {
        "ORBIT", "GRASP"}))  # fmt: skip
    assert cands == [("ORBIT", (1.0,)), ("GRASP", ZERO), ("RELEASE", ())]
    planner = Planner(lib, parse_goal("tag=2", CUBE), cands, horizon=3, cfg=PlannerConfig())
    # p = (1 - floor) q + floor / K with floor 0.02 and K = 4 (A, B, G and UNKNOWN).
    hi, lo, half = 0.98 + 0.005, 0.005, 0.49 + 0.005
    # One action left: the even-odds GRASP from A, the sure ORBIT from B.
    p1 = {A: half, B: hi, G: 1.0, "?": 0.25}
    for s, want in p1.items():
        assert planner.success(s, 1) == pytest.approx(want, abs=1e-9)
    one = planner.decide(A, 1, grasping=False)
    assert (one.action, one.rho) == ("GRASP", ZERO) and one.success == pytest.approx(half)
    # Two left: ORBIT to B and then to G beats the GRASP and its second chance.
    grasp2 = half * p1[A] + lo * p1[B] + half * 1.0 + lo * p1["?"]
    orbit2 = lo * p1[A] + hi * p1[B] + lo * 1.0 + lo * p1["?"]
    assert orbit2 > grasp2
    two = planner.decide(A, 2, grasping=False)
    assert (two.action, two.rho) == ("ORBIT", (1.0,))
    assert two.success == pytest.approx(orbit2, abs=1e-9)
    assert planner.success(A, 2) == pytest.approx(orbit2, abs=1e-9)
    # The tie-break value: the discount once per action.
    assert planner.v[1][lib.index(A)] == pytest.approx(0.9 * half, abs=1e-9)
    # While holding, RELEASE is the only action; a GRASP tried from here is not chosen again.
    assert planner.decide(A, 2, grasping=True).action == "RELEASE"
    assert planner.decide(A, 1, grasping=False, exclude={1}).action == "ORBIT"
    assert planner.reachable and not Planner(lib, parse_goal("tag=3", CUBE), cands, 1).reachable


def test_the_planner_turns_the_cube_over_through_grasp_lift_and_place() -> None:
    """A -GRASP-> H -LIFT-> L -PLACE(-0.9)-> T (tag 2 on top), PLACE(+0.3) back to A, H -RELEASE->
    A: only the chain reaches the goal, each action where the world offers it."""
    H, L, T = f"{A} | grasp", f"{A} | grasp lifted", "ARtag:4 ARtag:2"
    edges = (
        ModelEdge(A, "GRASP", H, 5, ZERO, GRASP_SIGMA),
        ModelEdge(H, "LIFT", L, 5, (), ()),
        ModelEdge(H, "RELEASE", A, 5, (), ()),
        ModelEdge(L, "PLACE", T, 5, (-0.9,), (0.01,)),
        ModelEdge(L, "PLACE", A, 5, (0.3,), (0.01,)),
    )
    lib = Library.build({"ARcube": ((A, H, L, T), edges)})
    cands = with_release(edge_means(edges, {"GRASP", "PLACE"}) + [("LIFT", ())])
    assert cands == [("GRASP", ZERO), ("RELEASE", ()), ("LIFT", ()), ("PLACE", (-0.9,)),
                     ("PLACE", (0.3,))]  # fmt: skip
    planner = Planner(lib, parse_goal("top=2", CUBE), cands, horizon=3)
    # K = 5 (A, H, L, T, UNKNOWN): one edge's outcome 0.98 + 0.004, any other 0.004; UNKNOWN
    # counts as hands empty, and its GRASP (no edge) is uniform: P_1 = 0.2. (The other PLACE
    # edge's predictive tail at psi = -0.9 takes ~5e-7: the tolerance.)
    hi, lo = 0.984, 0.004
    assert planner.success(L, 1) == pytest.approx(hi, abs=1e-5)
    p1 = {A: lo, H: lo, L: hi, T: 1.0, "?": 0.2}
    lift2 = hi * p1[L] + lo * (p1[A] + p1[H] + p1[T] + p1["?"])
    assert planner.success(H, 2) == pytest.approx(lift2, abs=1e-5)
    assert planner.decide(A, 3, grasping=False).action == "GRASP"
    assert planner.decide(H, 2, grasping=True).action == "LIFT"
    place = planner.decide(L, 1, grasping=True, lifted=True)
    assert (place.action, place.rho) == ("PLACE", (-0.9,))
    assert planner.success(A, 3) > 0.95
    # What the hands' state does not offer is never chosen: no PLACE unlifted, no GRASP held.
    assert planner.decide(A, 3, grasping=False, exclude={0}).action == "GRASP"
    assert planner.decide(H, 1, grasping=True).action in ("RELEASE", "LIFT")


def test_a_place_that_left_the_object_as_it_was_rules_out_every_psi_that_turns_alike() -> None:
    # The world clips psi to the forearms' reach [-0.96, 0.35]: beyond an end, every psi is it.
    psis = (-3.14, -2.0, -0.96, -0.5, 0.35, 1.0, 3.0)
    cands = [("ORBIT", (-2.0,)), *(("PLACE", (p,)) for p in psis)]
    lift = LiftConfig()
    assert same_turns(cands, -2.5, lift) == {1, 2, 3}
    assert same_turns(cands, 2.0, lift) == {5, 6, 7}
    assert same_turns(cands, -0.5, lift) == {4}
    assert same_turns(cands, 0.0, lift) == set()


def test_the_plan_follows_the_policy_along_the_most_likely_outcomes() -> None:
    lib = _hand_library()
    cands = [("ORBIT", (1.0,)), ("GRASP", ZERO)]
    planner = Planner(lib, parse_goal("tag=2", CUBE), cands, horizon=4)
    for remaining in (2, 4):  # two steps to the goal, however many are left
        d = planner.decide(A, remaining, grasping=False)
        path = planner.path(A, remaining, d, planner.t[d.index, lib.index(A)])
        assert [(s.aspect, s.action, s.successor) for s in path] == [
            (A, "ORBIT", B), (B, "ORBIT", G)]  # fmt: skip
        assert path[0].success == d.success
        assert path[1].success == pytest.approx(planner.success(B, remaining - 1))
    # One action left: the even-odds GRASP, its first likeliest outcome G (ties: the first).
    d = planner.decide(A, 1, grasping=False)
    path = planner.path(A, 1, d, planner.t[d.index, lib.index(A)])
    assert [(s.action, s.successor) for s in path] == [("GRASP", A)]


def test_the_tolerance_lets_the_discount_pick_the_sooner_of_two_near_plans() -> None:
    # From A: ORBIT reaches G or stays at even odds; GRASP to B, then ORBIT to G, surely.
    edges = (
        ModelEdge(A, "ORBIT", G, 2, (1.0,), (0.01,)),
        ModelEdge(A, "ORBIT", A, 2, (1.0,), (0.01,)),
        ModelEdge(A, "GRASP", B, 5, ZERO, GRASP_SIGMA),
        ModelEdge(B, "ORBIT", G, 5, (1.0,), (0.01,)),
    )
    lib = Library.build({"ARcube": ((A, B, G), edges)})
    cands = [("ORBIT", (1.0,)), ("GRASP", ZERO)]
    goal = parse_goal("tag=2", CUBE)
    # Two actions left: the sure plan succeeds with 0.979, the risky one with 0.746 ...
    sure = Planner(lib, goal, cands, 2, PlannerConfig(discount=0.5, tolerance=0.0))
    assert sure.decide(A, 2, False).action == "GRASP"
    assert sure.decide(A, 2, False).success == pytest.approx(0.979, abs=1e-3)
    # ... but within a tolerance of 0.3 the discounted value (0.62 against 0.49) decides.
    near = Planner(lib, goal, cands, 2, PlannerConfig(discount=0.5, tolerance=0.3))
    quick = near.decide(A, 2, False)
    assert quick.action == "ORBIT" and quick.value == pytest.approx(0.5 * 0.6206, abs=1e-3)


def test_the_episode_seeds_are_the_same_for_every_planner_and_prefix_stable() -> None:
    assert episode_seeds(5, 3) == episode_seeds(5, 3)
    assert episode_seeds(3, 3) == episode_seeds(5, 3)[:3]
    assert episode_seeds(5, 4) != episode_seeds(5, 3)
    assert wilson(10, 10)[1] == 1.0 and 0.69 < wilson(10, 10)[0] < 0.73


@pytest.fixture(scope="module")
def tiny_library(tiny_collect, tmp_path_factory):
    """The tiny collect's 6 actions as a one-object library."""
    out = tmp_path_factory.mktemp("models")
    assert learn_main(["library", str(tiny_collect.reference), "--out", str(out)]) == 0
    return out


def test_a_tiny_real_episode_plans_and_acts_end_to_end(tiny_library, tmp_path, capsys) -> None:
    model = load_library(tiny_library)["ARcube"]
    # Tag 2 is in the 6 actions' model and in neither first view of root seed 0.
    assert "ARtag:2 ARtag:4" in dict(model.aspects)
    goal = "tag=2"
    runs = {}
    for planner in ("value", "random"):
        out = tmp_path / "plan" / planner
        args = ["plan", "--models", str(tiny_library), "--goal", goal, "--episodes", "2"]
        args += ["--budget", "3", "--planner", planner]
        args += ["--out", str(out), "--quiet"]
        assert use_main([*args, "--db", str(tmp_path / "atg.duckdb")]) == 0
        episodes = read_table(out, "episodes", schema=EPISODES).to_pylist()
        trace = read_table(out, "plan_trace", schema=TRACE).to_pylist()
        assert len(episodes) == 2 and len(trace) == sum(e["actions"] for e in episodes)
        for e in episodes:
            assert e["actions"] <= 3 and e["goal"] == goal
            steps = [r for r in trace if r["episode"] == e["episode"]]
            assert e["success"] == (steps[-1]["goal"] if steps else True)
            assert all(not r["goal"] for r in steps[:-1])  # it stops at the goal
        summary = json.loads((out / "summary.json").read_text())
        assert summary["episodes"] == 2 and 0.0 <= summary["success_rate"] <= 1.0
        runs[planner] = episodes
    # The same episodes: the same poses, the same first views.
    starts = {k: [(e["seed"], e["start_aspect"]) for e in v] for k, v in runs.items()}
    assert len(set(map(tuple, starts.values()))) == 1
    value = tmp_path / "plan" / "value"
    value_trace = read_table(value, "plan_trace", schema=TRACE).to_pylist()
    assert all(r["success_p"] is not None for r in value_trace)
    assert sum(e["actions"] for e in runs["value"]) >= 1  # the first views miss the goal


def test_plan_bad_input_is_one_line_and_exit_2(tiny_library, tmp_path, capsys) -> None:
    base = ["plan", "--models", str(tiny_library), "--out", str(tmp_path / "p"), "--quiet"]
    for goal, says in (("tag=9", "has no tag"), ("aspect=ARtag:5 ARtag:3", "unreachable")):
        assert use_main([*base, "--goal", goal]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("use plan: error: goal ") and "\n" not in err and says in err
    assert use_main([*base, "--goal", "held", "--object", "ARbox"]) == 2
    assert "ARbox" in capsys.readouterr().err
    # The tiny ORBIT+GRASP model never turned the cube: no aspect of it has tag 3 on top.
    assert use_main([*base, "--goal", "top=3", "--actions", "orbit,grasp,lift,place"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("use plan: error: goal 'top=3'") and "unreachable" in err
    assert not (tmp_path / "p").exists()


def test_the_library_budget_keeps_exactly_the_first_actions(tiny_collect, tmp_path) -> None:
    run = tiny_collect.reference
    for budget in (2, 4):
        out = tmp_path / f"b{budget}"
        assert learn_main(["library", str(run), "--out", str(out), "--budget", str(budget)]) == 0
        model = load_library(out)["ARcube"]
        assert model.budget == budget
        assert sum(e.n for e in model.edges) == budget  # every action one rho on one edge
    rows = read_table(run, "experiences").sort_by("step").slice(0, 4).to_pylist()
    want = sorted({(r["aspect_before"], r["action"], r["aspect_after"]) for r in rows})
    have = [(e.aspect_from, e.action, e.aspect_to) for e in model.edges]
    assert have == want


def test_the_planning_benchmark_prints_its_figures(tiny_library) -> None:
    """`python -m bench.plan` on the tiny library: both costs and their ratio as name: value."""
    done = subprocess.run(
        [sys.executable, "-m", "bench.plan", "--models", str(tiny_library), "--steps", "3"]
        + ["--episodes", "1", "--goal", "tag=2"],
        capture_output=True,
        text=True,
        check=True,
        timeout=600,
    )
    figures = dict(line.split(": ", 1) for line in done.stdout.splitlines())
    assert {"startup", "collect_action", "plan_action", "plan_over_collect"} <= set(figures)
    assert "kB an episode" in figures["recording_per_episode"]
    # Three actions less a start-up timed apart: a figure, not one whose sign means anything.
    assert math.isfinite(float(figures["plan_over_collect"]))


def _packed(rgb: list[int]) -> int:
    """A colour as the recording stores it (RGBA in one u32)."""
    return (rgb[0] << 24) | (rgb[1] << 16) | (rgb[2] << 8) | 0xFF


def _rows(path: Path, entity: str, column: str) -> dict[int, list]:
    """{t: the column's value} of one entity's non-static rows in a recording."""
    out = {}
    for chunk in rr.chunk.RrdReader(path).stream():
        batch = chunk.to_record_batch()
        if chunk.entity_path == f"/{entity}" and column in batch.schema.names:
            out.update(
                zip(batch.column("t").to_pylist(), batch.column(column).to_pylist(), strict=True)
            )
    return out


def test_episodes_are_recorded_with_the_plan_on_the_graph_and_decide_alike(
    tiny_library, tmp_path
) -> None:
    base = ["plan", "--models", str(tiny_library), "--goal", "tag=2", "--episodes", "2"]
    base += ["--budget", "3", "--quiet", "--db", str(tmp_path / "atg.duckdb")]
    on, off = tmp_path / "plan" / "on", tmp_path / "plan" / "off"
    assert use_main([*base, "--out", str(on)]) == 0
    assert use_main([*base, "--out", str(off), "--no-recording"]) == 0
    assert not (off / "recordings").exists()
    # Pure logging: the same decisions, the same rows (wall times aside).
    trace = read_table(on, "plan_trace", schema=TRACE)
    assert trace.replace_schema_metadata(None).equals(
        read_table(off, "plan_trace", schema=TRACE).replace_schema_metadata(None)
    )
    episodes = [
        read_table(d, "episodes", schema=EPISODES).drop(["wall_s_per_action"]) for d in (on, off)
    ]
    bare = [t.replace_schema_metadata(None) for t in episodes]
    assert bare[0].equals(bare[1])
    paths = sorted((on / "recordings").iterdir())
    assert [p.name for p in paths] == ["episode-00000.rrd", "episode-00001.rrd"]
    rerun = Path(sys.executable).with_name("rerun")
    subprocess.run([str(rerun), "rrd", "verify", *map(str, paths)], check=True, timeout=120)
    assert all(rr.chunk.RrdReader(p).blueprints() for p in paths)  # the layout travels along
    rows = trace.to_pylist()
    for path, e in zip(paths, episodes[0].to_pylist(), strict=True):
        steps = {r["t"]: r for r in rows if r["episode"] == e["episode"]}
        every = range(e["actions"] + 1)  # after 0 .. all the actions
        assert set(_rows(path, CAMERA, "EncodedImage:blob")) == set(every)
        nodes = _rows(path, GRAPH, "GraphNodes:node_ids")
        colours = _rows(path, GRAPH, "GraphNodes:colors")
        assert set(nodes) == set(every) and _rows(path, GRAPH, "GraphEdges:edges")
        labels = _rows(path, PATH, "Arrows2D:labels")
        loops = _rows(path, f"{PATH}_loops", "LineStrips2D:labels")
        for t in every:
            here = steps[t]["aspect_after"] if t else e["start_aspect"]
            current = here if here in nodes[t] else "?"
            assert colours[t][nodes[t].index(current)] == _packed(_CURRENT)
            plan = labels[t] + loops[t]
            if t == e["actions"]:
                assert not plan  # the goal, or the budget spent: nothing left to plan
                continue
            # The plan starts with the action the episode took next, drawn on the graph.
            assert any(p.startswith(f"1. {steps[t + 1]['action']} ") for p in plan)
            assert _packed(_ON_PATH) in colours[t] or len(plan) == 1
        assert set(_rows(path, ACTION_LOG, "TextLog:text")) == set(every) - {0}
        assert set(_rows(path, STEPS, "TextDocument:text")) == set(every)
