"""The recording's per-step graph snapshots: the cached ones equal a fresh build at every step."""

from __future__ import annotations

from bench.standin import make_standin, rollout
from collect.collector import GraphSnapshots
from collect.recording import AtgEdge, AtgSnapshot
from learn import Learner, LearnerConfig, closed_loop

BOTH = ("ORBIT", "GRASP")


def atg_snapshot(learner: Learner, step: int, current: str) -> AtgSnapshot:
    """The snapshot built afresh from every edge (the collector's before GraphSnapshots)."""
    atg, f = learner.model.atg, learner.model.q.f
    edges = tuple(
        AtgEdge(
            s, action, s2, edge.n, tuple(float(v) for v in edge.mu), f.get((s, action, s2), 0.0)
        )
        for (s, action, s2), edge in atg.edges.items()
    )
    visits = tuple(node.visits for node in atg.nodes.values())
    return AtgSnapshot(step, tuple(atg.nodes), edges, visits, current)


def test_cached_snapshots_equal_fresh_ones_after_every_step() -> None:
    learner = Learner(LearnerConfig(), actions=BOTH, seed=4)
    snapshots = GraphSnapshots(learner)
    aspect, env = make_standin(4)
    changed = 0
    previous = None
    for t in closed_loop(learner, env, aspect, 200):
        fresh = atg_snapshot(learner, t.step, t.after)
        cached = snapshots.take(t.step, t.after)
        assert cached == fresh, t.step
        if previous is not None and previous.edges != fresh.edges[: len(previous.edges)]:
            changed += 1  # an edge already listed changed: the cache had to notice
        previous = fresh
    assert changed > 100 and len(fresh.edges) > 10  # the graph grew and its edges changed


def test_after_a_resume_the_snapshots_follow_the_rebuilt_model() -> None:
    aspect, env = make_standin(5)
    log = rollout(Learner(LearnerConfig(), actions=BOTH, seed=5), env, aspect, 40)
    learner = Learner(LearnerConfig(), actions=BOTH, seed=5)
    snapshots = GraphSnapshots(learner)
    learner.resume(log)  # as the collector does, after building its SegmentLog
    after = log.column("aspect_after")[-1].as_py()
    assert snapshots.take(39, after) == atg_snapshot(learner, 39, after)
    for t in closed_loop(learner, env, after, 40):
        assert snapshots.take(40 + t.step, t.after) == atg_snapshot(learner, 40 + t.step, t.after)
