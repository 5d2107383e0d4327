"""The online learner: action availability, selection kinds, determinism and resume."""

import json
import math

import numpy as np
import pyarrow as pa
import pytest

from atglab.config_io import from_dict, to_dict
from atglab.schemas import EXPERIENCES
from bench.standin import make_standin, rollout
from learn import Learner, LearnerConfig
from learn._config import LATE_AFTER, LOOKAHEAD

BOTH = ("ORBIT", "GRASP")


def _trace(learner, steps, seed=0):
    aspect, env = make_standin(seed)
    return rollout(learner, env, aspect, steps)


def test_release_is_the_only_action_while_grasping():
    # rule "coverage" covering draws the type at random; "plan" picks it deterministically.
    for policy in ("imsl", "random"):
        learner = Learner(LearnerConfig(policy=policy, rule="coverage"), actions=BOTH, seed=1)
        for aspect, flag in (("ARtag:0 | grasp", False), ("ARtag:0", True)):
            sel = learner.select(aspect, grasping=flag)
            assert sel.action == "RELEASE" and sel.rho.shape == (0,)
        actions = {learner.select("ARtag:0").action for _ in range(40)}
        assert actions == {"ORBIT", "GRASP"}  # RELEASE never offered when not grasping


def test_action_set_is_checked():
    for bad in ((), ("RELEASE",), ("ORBIT", "ORBIT"), ("PUSH",)):
        with pytest.raises(ValueError):
            Learner(LearnerConfig(), actions=bad)


def test_coverage_never_refines_and_stays_in_the_boxes():
    learner = Learner(LearnerConfig(rule="coverage"), actions=BOTH, seed=2)
    assert learner.select("ARtag:0").selection == "coverage"  # nothing known about ARtag:0 yet
    learner.update("ARtag:0", "GRASP", [0.09, 0.07, 0.19], "ARtag:0 | grasp", 0)  # f = 0.5
    space = learner.model.spaces["GRASP"]
    for _ in range(30):
        sel = learner.select("ARtag:0")
        assert sel.selection == "coverage"  # a valued edge does not pull the rule to it
        if sel.action == "GRASP":
            assert np.all(sel.rho >= space.low) and np.all(sel.rho <= space.high)
        else:
            assert -math.pi <= sel.rho[0] < math.pi


def test_random_policy_is_uniform_in_the_box_and_still_builds_the_atg():
    learner = Learner(LearnerConfig(policy="random"), actions=BOTH, seed=3)
    table = _trace(learner, 200)
    assert set(table.column("selection").to_pylist()) == {"random"}
    rows = table.to_pylist()
    grasps = np.array([r["rho"] for r in rows if r["action"] == "GRASP"])
    space = learner.model.spaces["GRASP"]
    assert np.all(grasps >= space.low) and np.all(grasps < space.high)
    assert len(learner.model.atg.edges) > 10


def test_same_seed_same_selections_other_seed_other_selections():
    a = _trace(Learner(LearnerConfig(), actions=BOTH, seed=11), 150)
    b = _trace(Learner(LearnerConfig(), actions=BOTH, seed=11), 150)
    c = _trace(Learner(LearnerConfig(), actions=BOTH, seed=12), 150)
    assert a.equals(b)
    assert a.column("rho").to_pylist() != c.column("rho").to_pylist()


@pytest.mark.parametrize(
    ("policy", "rule", "coverage", "late"),
    [
        (
            "imsl",
            "coverage",
            "lhs",
            {"alpha": 0.5, "gamma": 0.5, "orbit_batch": 0, "late_batch": 0},
        ),
        ("imsl", "plan", "sobol", {}),
        ("imsl", "plan", "sobol", {"orbit_batch": 4, "late_batch": 8}),
        ("imsl", "plan", "lhs", {}),
        ("random", "coverage", "lhs", {}),
    ],
)
def test_resume_from_the_log_continues_exactly_like_an_uninterrupted_run(
    policy, rule, coverage, late
):
    config = LearnerConfig(policy=policy, rule=rule, coverage=coverage, **late)
    whole = _trace(Learner(config, actions=BOTH, seed=5), 240).to_pylist()
    resumed = Learner(config, actions=BOTH, seed=5)
    resumed.resume(_trace(Learner(config, actions=BOTH, seed=5), 120))
    for row in whole[120:]:  # the outcomes come from the uninterrupted log
        sel = resumed.select(row["aspect_before"])
        assert (sel.action, sel.rho.tolist(), sel.selection) == (
            row["action"],
            row["rho"],
            row["selection"],
        )
        out = resumed.update(
            row["aspect_before"], sel.action, sel.rho, row["aspect_after"], row["step"]
        )
        assert (out.reward, out.value) == (row["reward"], row["value"])


def test_plan_rule_is_deterministic_tries_each_type_and_spends_whole_batches():
    config = LearnerConfig()  # the default: rule "plan", Sobol coverage
    a = _trace(Learner(config, actions=BOTH, seed=21), 200)
    b = _trace(Learner(config, actions=BOTH, seed=21), 200)
    assert a.equals(b)
    assert set(a.column("selection").to_pylist()) == {"coverage"}
    rows = a.to_pylist()
    assert {"ORBIT", "GRASP", "RELEASE"} <= {r["action"] for r in rows}


def _orbit_thetas(rows) -> list[list[float]]:
    by_aspect: dict[str, list[float]] = {}
    for r in rows:
        if r["action"] == "ORBIT":
            by_aspect.setdefault(r["aspect_before"], []).append(r["rho"][0])
    return list(by_aspect.values())


def _stratified(thetas: list[float]) -> bool:
    size = len(thetas)
    strata = np.floor((np.array(thetas) + math.pi) / (2 * math.pi) * size).astype(int)
    return sorted(strata) == list(range(size))


def test_plan_rule_spends_every_batch_whole_early_and_late():
    # Reordering must not change *which* points are used. Every batch (8, a discovery block
    # drawn on to 32, or 32 once LATE_AFTER points were drawn) ends on a multiple of 32, so at
    # every aspect each aligned run of 32 ORBITs is whole batches of the one Sobol sequence:
    # one point in each of its 32 strata, early and late.
    rows = _trace(Learner(LearnerConfig(), seed=3), 900).to_pylist()
    checked = [0, 0]
    for thetas in _orbit_thetas(rows):
        for k in range(0, len(thetas) - 31, 32):
            assert _stratified(thetas[k : k + 32])
            checked[k >= LATE_AFTER] += 1
    assert checked[0] >= 8 and checked[1] >= 4, checked


def test_resume_rejects_a_log_from_another_seed():
    log = _trace(Learner(LearnerConfig(), seed=5), 30)
    with pytest.raises(ValueError, match="resume diverged at step 0"):
        Learner(LearnerConfig(), seed=6).resume(log)


def test_config_validates_and_round_trips():
    box = [[-0.1, 0.1], [-0.1, 0.1], [0, 0.2]]
    config = LearnerConfig(alpha=0.3, rule="coverage", grasp_box=box)
    assert from_dict(LearnerConfig, json.loads(json.dumps(to_dict(config)))) == config
    for bad in (
        {"alpha": 0.0},
        {"gamma": 1.0},
        {"rule": "best"},
        {"policy": "ucb"},
        {"lhs_batch": 0},
        {"lhs_batch": 12},  # Sobol coverage needs a power of 2
        {"coverage": "halton"},
        {"stop_visits": -1},
        {"late_batch": 128},  # every batch must divide LATE_AFTER
        {"orbit_batch": 4, "late_batch": 32, "lhs_batch": 128},
        {"grasp_box": ((0, 1), (0, 1))},
        {"grasp_box": ((1, 0),) * 3},
    ):
        with pytest.raises(ValueError):
            LearnerConfig(**bad)
    with pytest.raises(ValueError, match="unknown config field 'beta'"):
        from_dict(LearnerConfig, {"beta": 1})


def test_resume_recovers_the_grasping_flag_from_the_logged_action():
    # The world may report a grasp its aspect string does not show; the log still replays.
    script = [("A", False, "A"), ("A", True, "A"), ("A", False, "B"), ("B", False, "A")]
    online = Learner(LearnerConfig(), actions=BOTH, seed=9)
    rows = []
    for step, (aspect, grasping, after) in enumerate(script):
        sel = online.select(aspect, grasping)
        out = online.update(aspect, sel.action, sel.rho, after, step)
        rows.append(
            {"run_id": "r", "step": step, "action": sel.action, "rho": sel.rho.tolist(),
             "aspect_before": aspect, "aspect_after": after, "selection": sel.selection,
             "reward": out.reward, "value": out.value, "sim_time_start": 0.0,
             "sim_time_end": 0.0, "converged": False}
        )  # fmt: skip
    assert rows[1]["action"] == "RELEASE"
    resumed = Learner(LearnerConfig(), actions=BOTH, seed=9)
    resumed.resume(pa.Table.from_pylist(rows, schema=EXPERIENCES))
    for _ in range(5):
        a, b = online.select("A"), resumed.select("A")
        assert (a.action, a.rho.tolist(), a.selection) == (b.action, b.rho.tolist(), b.selection)


def _held_once(config: LearnerConfig) -> Learner:
    """A learner that has orbited at ARtag:0 and held one grasp there (released), none failed."""
    learner = Learner(config, actions=BOTH, seed=4)
    learner.update("ARtag:0", "ORBIT", [1.5], "ARtag:1", 0)
    learner.update("ARtag:1", "ORBIT", [-1.5], "ARtag:0", 1)
    learner.update("ARtag:0", "GRASP", [0.0, 0.0, 0.05], "ARtag:0 | grasp", 2)
    learner.update("ARtag:0 | grasp", "RELEASE", [], "ARtag:0", 3)
    return learner


def test_plan_rule_looks_for_a_failed_grasp_where_grasps_only_held():
    # grasp_discovery "both": a held grasp is not the only outcome of GRASP at a view; until a
    # failure (the view itself) was seen, GRASP takes the least explored stratum of its batch.
    learner = _held_once(LearnerConfig())
    policy, space = learner._policy, learner.model.spaces["GRASP"]
    candidates = policy._coverage.remaining("ARtag:0", "GRASP").copy()
    assert policy._best_point("ARtag:0", "GRASP")[1] == 1.0 + LOOKAHEAD  # forced: the top
    sel = learner.select("ARtag:0")
    assert sel.action == "GRASP"
    # The point farthest from the held grasp, in the box-normalised metric the density uses.
    dist = np.linalg.norm((candidates - np.array([0.0, 0.0, 0.05])) / space.width, axis=1)
    assert np.allclose(sel.rho, candidates[int(np.argmax(dist))])
    # Once a failure is known, discovery is over: the same state with a failed grasp added
    # no longer forces GRASP's score to the top.
    learner.update("ARtag:0", "GRASP", sel.rho, "ARtag:0", 4)
    edges = learner.model.atg.out["ARtag:0"]
    assert {e.key[2] for e in edges if e.key[1] == "GRASP"} == {"ARtag:0", "ARtag:0 | grasp"}
    _, score = policy._best_point("ARtag:0", "GRASP")
    assert score < 1.0 + LOOKAHEAD


def test_plan_rule_with_a_discovery_batch_spends_aligned_blocks_whole():
    config = LearnerConfig()  # the default: discovery blocks of 32
    rows = _trace(Learner(config, seed=3), 300).to_pylist()
    by_aspect: dict[str, list[float]] = {}
    for r in rows:
        by_aspect.setdefault(r["aspect_before"], []).append(r["rho"][0])
    full = [t[:32] for t in by_aspect.values() if len(t) >= 32]
    assert full  # every aspect starts discovering: its first batch is drawn on to 32
    for thetas in full:
        strata = np.floor((np.array(thetas) + math.pi) / (2 * math.pi) * 32).astype(int)
        assert sorted(strata) == list(range(32))
    # ARtag:0 has one ORBIT edge of the two visual aspects known: discovering, so its first
    # batch of 8 is drawn on to 32 before a point is taken.
    learner = Learner(config, seed=4)
    learner.update("ARtag:0", "ORBIT", [1.5], "ARtag:1", 0)
    learner.update("ARtag:1", "ORBIT", [-1.5], "ARtag:0", 1)
    assert learner.select("ARtag:0").action == "ORBIT"
    assert len(learner._policy._coverage.remaining("ARtag:0", "ORBIT")) == 32 - 1
