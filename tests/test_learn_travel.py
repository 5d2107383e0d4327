"""Travel values (learn/_travel.py): value iteration over the learned ATG against a plain
Python Bellman iteration, and the pull through GRASP, LIFT and PLACE to an unvisited face."""

import numpy as np

from learn import Learner, LearnerConfig
from learn._actions import action_spaces, available_actions, is_grasping, is_lifted
from learn._atg import ATG
from learn._travel import GAMMA, V_MAX, travel_values

LIFTING = ("ORBIT", "GRASP", "LIFT", "PLACE")


def _graph(experiences):
    """An ATG from (s, action, rho, s') tuples and f = 0.5 ** (index + 1) per edge."""
    atg = ATG(action_spaces(), 0.1)
    for step, (s, action, rho, s2) in enumerate(experiences):
        atg.observe(s, action, np.array(rho, dtype=float), s2, step)
    f = {key: 0.5 ** (i + 1) for i, key in enumerate(atg.edges)}
    return atg, f


def _bellman(atg, f, actions, unknown, sweeps=3000):
    """The same values by the definition, one aspect and one edge at a time."""
    v = dict.fromkeys(atg.nodes, V_MAX)
    for _ in range(sweeps):
        new = {}
        for s in atg.nodes:
            if not atg.out[s]:
                new[s] = V_MAX
                continue
            best = -1.0
            for action in available_actions(actions, is_grasping(s), is_lifted(s)):
                edges = [e for e in atg.out[s] if e.key[1] == action]
                if not edges:
                    best = max(best, V_MAX)
                    continue
                total = sum(e.n for e in edges) + unknown
                worth = unknown * V_MAX
                for e in edges:
                    travel = GAMMA * v[e.key[2]] if e.key[2] != s else 0.0
                    worth += e.n * (f[e.key] + travel)
                best = max(best, worth / total)
            new[s] = best
        v = new
    return v


CHAIN = [
    ("A1", "ORBIT", [0.5], "A2"),
    ("A2", "ORBIT", [-0.5], "A1"),
    ("A1", "ORBIT", [0.1], "A1"),
    ("A1", "GRASP", [0.0, 0.0, 0.0], "A1 | grasp"),
    ("A1", "GRASP", [0.05, 0.0, 0.1], "A1"),
    ("A2", "GRASP", [0.05, 0.0, 0.1], "A2"),
    ("A1 | grasp", "RELEASE", [], "A1"),
    ("A1 | grasp", "LIFT", [], "A1 | grasp lifted"),
    ("A1 | grasp lifted", "PLACE", [0.0], "A1"),
    ("A1 | grasp lifted", "PLACE", [-3.0], "B1"),
]


def test_values_match_the_bellman_equation():
    atg, f = _graph(CHAIN)
    fast = travel_values(atg, f, LIFTING, 1.0)
    slow = _bellman(atg, f, LIFTING, 1.0)
    assert fast.keys() == slow.keys()
    for s in fast:
        assert abs(fast[s] - slow[s]) < 1e-7, s
    assert fast["B1"] == V_MAX  # never acted from: all still to learn
    assert all(v <= V_MAX + 1e-12 for v in fast.values())


def test_a_fresh_face_pulls_through_grasp_lift_and_place():
    # The same views, every type tried at each, once with a PLACE that turned the cube to a face
    # never acted from and once with every PLACE back to the same face: the fresh face is worth
    # more at the lift, the hold and the view the GRASP starts from, each discounted once more.
    atg, f = _graph(CHAIN)
    same, f_same = _graph(CHAIN[:-1] + [("A1 | grasp lifted", "PLACE", [-3.0], "A1")])
    deep, flat = travel_values(atg, f, LIFTING, 1.0), travel_values(same, f_same, LIFTING, 1.0)
    assert deep["A1 | grasp lifted"] > flat["A1 | grasp lifted"]
    assert deep["A1 | grasp"] > flat["A1 | grasp"]
    assert deep["A1"] > flat["A1"]


def test_a_self_loop_adds_only_its_value():
    atg, f = _graph([("A1", "ORBIT", [0.1], "A1")])
    v = travel_values(atg, f, ("ORBIT",), 1.0)
    assert abs(v["A1"] - (f[("A1", "ORBIT", "A1")] + V_MAX) / 2) < 1e-12


def test_only_lift_runs_travel():
    # ORBIT and ORBIT+GRASP keep the one-step look-ahead, so their runs are as measured.
    for actions, deep in ((("ORBIT",), False), (("ORBIT", "GRASP"), False), (LIFTING, True)):
        learner = Learner(LearnerConfig(), actions=actions, seed=0)
        assert learner._policy._deep is deep
