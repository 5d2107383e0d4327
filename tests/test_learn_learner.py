"""The online learner: action availability, selection kinds, determinism and resume."""

import json
import math

import numpy as np
import pyarrow as pa
import pytest

from atglab.config_io import from_dict, to_dict
from atglab.schemas import EXPERIENCES
from lab.compare import rollout
from lab.standin import make_standin
from learn import Learner, LearnerConfig

BOTH = ("ORBIT", "GRASP")


def _trace(learner, steps, seed=0):
    aspect, env = make_standin(seed)
    return rollout(learner, env, aspect, steps)


def test_release_is_the_only_action_while_grasping():
    # rule "coverage" draws the type at random; "plan" picks it deterministically (tested below).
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


def test_selection_kinds_and_boxes():
    learner = Learner(LearnerConfig(rule="greedy", tau=0.1), actions=BOTH, seed=2)
    first = learner.select("ARtag:0")
    assert first.selection == "coverage"  # nothing known about ARtag:0 yet
    learner.update("ARtag:0", "GRASP", [0.09, 0.07, 0.19], "ARtag:0 | grasp", 0)  # f = 0.5 > tau
    space = learner.model.spaces["GRASP"]
    for _ in range(30):
        sel = learner.select("ARtag:0")
        assert sel.selection == "refine" and sel.action == "GRASP"
        assert np.all(sel.rho >= space.low) and np.all(sel.rho <= space.high)  # clipped
    learner.update("ARtag:1", "ORBIT", [3.1], "ARtag:1", 1)
    for _ in range(30):
        theta = learner.select("ARtag:1", grasping=False).rho[0]
        assert -math.pi <= theta < math.pi  # a draw around 3.1 wraps instead of leaving [-pi, pi)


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
        ("imsl", "value", "lhs", {}),
        ("imsl", "plan", "sobol", {}),
        ("imsl", "plan", "sobol", {"lhs_batch": 8, "late_batch": 16, "late_after": 16}),
        ("imsl", "plan", "lhs", {}),
        ("imsl", "plan", "sobol", {"grasp_discovery": "held", "seek_missing": True}),
        ("imsl", "plan", "sobol", {"discovery_batch": 0}),
        ("random", "value", "lhs", {}),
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
    # Batches of 8 (discovery blocks off; the default's blocks of 32: the test below).
    plain = LearnerConfig(discovery_batch=0)
    rows = _trace(Learner(plain, actions=BOTH, seed=21), 200).to_pylist()
    assert _check_orbit_strata(rows, plain) >= (4, 0)


def _check_orbit_strata(rows, config) -> tuple[int, int]:
    """Reordering must not change *which* points are used: at every aspect, each completed ORBIT
    batch (orbit_batch points until late_after were drawn, then late_batch) has one point in each
    of its strata. Returns the (early, late) batches checked."""
    by_aspect: dict[str, list[float]] = {}
    for r in rows:
        if r["action"] == "ORBIT":
            by_aspect.setdefault(r["aspect_before"], []).append(r["rho"][0])
    checked = [0, 0]
    for thetas in by_aspect.values():
        k = 0
        while True:
            late = k >= config.late_after
            size = config.late_batch if late else (config.orbit_batch or config.lhs_batch)
            if k + size > len(thetas):
                break
            strata = np.floor((np.array(thetas[k : k + size]) + math.pi) / (2 * math.pi) * size)
            assert sorted(strata.astype(int)) == list(range(size))
            checked[late] += 1
            k += size
    return checked[0], checked[1]


def test_plan_rule_spends_its_widened_late_batches_whole_too():
    config = LearnerConfig(orbit_batch=4, late_batch=16, late_after=16, discovery_batch=0)
    rows = _trace(Learner(config, seed=3), 300).to_pylist()
    early, late = _check_orbit_strata(rows, config)
    assert early >= 8 and late >= 4


def test_resume_rejects_a_log_from_another_seed():
    log = _trace(Learner(LearnerConfig(), seed=5), 30)
    with pytest.raises(ValueError, match="resume diverged at step 0"):
        Learner(LearnerConfig(), seed=6).resume(log)


def test_config_validates_and_round_trips():
    config = LearnerConfig(alpha=0.3, rule="greedy", grasp_box=[[-0.1, 0.1], [-0.1, 0.1], [0, 0.2]])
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
        {"lookahead": -0.5},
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
    assert score < 1.0 + learner.config.lookahead


def test_plan_rule_with_held_discovery_stops_forcing_grasps_after_one_hold():
    learner = _held_once(LearnerConfig(grasp_discovery="held"))
    _, score = learner._policy._best_point("ARtag:0", "GRASP")
    assert score < 1.0 + learner.config.lookahead
    _, forced = _held_once(LearnerConfig())._policy._best_point("ARtag:0", "GRASP")
    assert forced == 1.0 + LearnerConfig().lookahead


def test_plan_rule_seek_missing_values_an_aspect_with_missing_orbit_edges():
    plain, seek = (_held_once(LearnerConfig(seek_missing=b)) for b in (False, True))
    for learner in (plain, seek):  # consume the value of ARtag:1's one edge
        for step in range(4, 8):
            learner.update("ARtag:1", "ORBIT", [-1.5], "ARtag:0", step)
    # ARtag:1 has one ORBIT edge of the two visual aspects known: still missing one.
    assert seek._policy._v("ARtag:1") == 1.0
    assert plain._policy._v("ARtag:1") < 1.0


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
    # Off, the first ORBITs at an aspect are batches of 8: other points.
    plain = _trace(Learner(LearnerConfig(discovery_batch=0), seed=3), 300).to_pylist()
    assert [r["rho"] for r in plain] != [r["rho"] for r in rows]


def test_grasp_discovery_and_seek_missing_are_validated():
    with pytest.raises(ValueError, match="grasp_discovery"):
        LearnerConfig(grasp_discovery="fail")
    with pytest.raises(ValueError, match="seek_missing"):
        LearnerConfig(seek_missing=1)
    for bad in ({"discovery_batch": 48}, {"discovery_batch": -32}, {"discovery_batch": 1.5}):
        with pytest.raises(ValueError, match="discovery_batch"):
            LearnerConfig(**bad)
    assert LearnerConfig(discovery_batch=4).discovery_batch == 4  # below a batch: a no-op
    assert LearnerConfig(coverage="lhs").discovery_batch == 32  # ignored with LHS
