"""The model library (Parquet + JSON, provenance) and identification episodes on the simulator."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from atglab.parts import read_table, write_part
from learn import LearnerConfig, available_actions
from learn.__main__ import main as learn_main
from learn.forward import ModelEdge
from learn.library import MODEL_EDGES, LibraryError, build_library, load_library
from learn.ring import Ring
from use.belief import Library
from use.episode import IdentifyConfig, _State, candidates, offered, run_episode
from use.identify import episode_plan
from use.ring_belief import RingLibrary

ROWS = [
    ("a", "ORBIT", [0.5], "b"),
    ("b", "ORBIT", [0.6], "a"),
    ("a", "ORBIT", [0.4], "b"),
    ("b", "GRASP", [0.0, 0.0, 0.05], "b | grasp"),
    ("b | grasp", "RELEASE", [], "b"),
]


def _run(
    run_manifest,
    root: Path,
    name: str,
    obj: str | None,
    rows_in: list | None = None,
    extra: dict | None = None,
) -> Path:
    """A run folder with a hand-written experiences table and manifest (the collector's form)."""
    run = root / name
    rows = [
        {
            "run_id": name,
            "step": i,
            "action": action,
            "rho": rho,
            "aspect_before": s,
            "aspect_after": s2,
            "selection": "coverage",
            "reward": 0.0,
            "value": 0.0,
            "sim_time_start": float(i),
            "sim_time_end": float(i) + 0.5,
            "converged": True,
            "centre": [1.0, 0.0, 0.145],
        }
        for i, (s, action, rho, s2) in enumerate(ROWS if rows_in is None else rows_in)
    ]
    write_part(run, "experiences", 0, pa.Table.from_pylist(rows))
    world = {} if obj is None else {"object": obj}
    return run_manifest(
        run, seed=3, config={"world": world}, code_version="0.1.0+test", extra=extra or {}
    )


def test_library_round_trip_with_provenance(tmp_path, run_manifest) -> None:
    old = _run(run_manifest, tmp_path / "runs", "old", None)  # before the catalogue: the ARcube
    box = _run(run_manifest, tmp_path / "runs", "box", "ARbox")
    out = tmp_path / "models"
    assert learn_main(["library", str(old), str(box), "--out", str(out), "--budget", "3"]) == 0
    models = load_library(out)
    assert sorted(models) == ["ARbox", "ARcube"]
    p = models["ARbox"].provenance
    assert (p.run_id, p.object, p.reward, p.rule, p.budget, p.seed) == (
        "box",
        "ARbox",
        "diffvar",
        LearnerConfig().rule,  # no learner config in the manifest: the default rule
        3,
        3,
    )
    assert p.run_code_version == "0.1.0+test" and p.code_version
    edges = models["ARbox"].edges
    assert [(e.aspect_from, e.aspect_to, e.n) for e in edges] == [("a", "b", 2), ("b", "a", 1)]
    assert edges[0].mu[0] == pytest.approx(0.45, abs=1e-3)  # circular mean of 0.5 and 0.4
    table = read_table(out / "ARbox", "model_edges", schema=MODEL_EDGES)
    assert table.column("object").to_pylist() == ["ARbox", "ARbox"]
    # The full run: GRASP and RELEASE edges too, the grasp aspect a node.
    full = build_library([box], tmp_path / "full")[0]
    assert {e.action for e in full.edges} == {"ORBIT", "GRASP", "RELEASE"}
    assert "b | grasp" in dict(full.aspects)


def test_runs_of_one_object_pool_into_one_model_like_one_long_run(tmp_path, run_manifest) -> None:
    more = [
        ("a", "ORBIT", [0.7], "b"),
        ("b", "ORBIT", [-2.0], "c"),
        ("c", "ORBIT", [1.0], "a"),
        ("a", "ORBIT", [0.3], "b"),
    ]
    a = _run(run_manifest, tmp_path / "runs", "box-1", "ARbox")
    b = _run(run_manifest, tmp_path / "runs", "box-0", "ARbox", more)
    cube = _run(run_manifest, tmp_path / "runs", "cube", None)
    both = _run(run_manifest, tmp_path / "runs", "both", "ARbox", more + ROWS)
    out = tmp_path / "models"
    assert learn_main(["library", str(a), str(cube), str(b), "--out", str(out)]) == 0
    models = load_library(out)
    pooled, single = models["ARbox"], models["ARcube"]
    # Provenance of each run, in run-id order; one run's model keeps its single provenance.
    assert [p.run_id for p in pooled.runs] == ["box-0", "box-1"]
    assert pooled.run_id == "box-0+box-1" and pooled.budget == len(ROWS) + len(more)
    assert single.provenance.run_id == "cube"
    with pytest.raises(ValueError, match="pooled from 2 runs"):
        pooled.provenance  # noqa: B018
    # The pooled fit is the fit of all the samples: one run holding both tables gives it.
    reference = build_library([both], tmp_path / "one")[0]
    assert [(e.aspect_from, e.action, e.aspect_to, e.n) for e in pooled.edges] == [
        (e.aspect_from, e.action, e.aspect_to, e.n) for e in reference.edges
    ]
    for got, want in zip(pooled.edges, reference.edges, strict=True):
        assert got.mu == pytest.approx(want.mu, abs=1e-12)
        assert got.sigma == pytest.approx(want.sigma, abs=1e-12)
    assert pooled.aspects == reference.aspects
    assert [e.n for e in pooled.edges if e.aspect_from == "a" and e.aspect_to == "b"] == [4]
    table = read_table(out / "ARbox", "model_edges", schema=MODEL_EDGES)
    assert table.column("n").to_pylist() == [e.n for e in pooled.edges]


def test_heldout_scores_a_run_best_under_its_own_objects_model(
    tmp_path, run_manifest, capsys
) -> None:
    from use.__main__ import main as analyze_main

    other = [
        ("a", "ORBIT", [-2.0], "c"),
        ("c", "ORBIT", [2.0], "a"),
        ("a", "ORBIT", [-2.1], "c"),
    ]
    box = _run(run_manifest, tmp_path / "runs", "box", "ARbox")
    cube = _run(run_manifest, tmp_path / "runs", "cube", "ARcube", other)
    fresh = _run(run_manifest, tmp_path / "runs", "fresh", "ARbox")  # the box's rows again
    out = tmp_path / "models"
    assert learn_main(["library", str(box), str(cube), "--out", str(out)]) == 0
    capsys.readouterr()
    assert analyze_main(["library-heldout", str(fresh), "--models", str(out)]) == 0
    lines = [line.split("\t") for line in capsys.readouterr().out.splitlines()[1:]]
    orbit = {m: float(v) for _, _, m, a, _, v in lines if a == "ORBIT"}
    assert orbit["ARbox"] > orbit["ARcube"] and all(v <= 0 for v in orbit.values())
    assert analyze_main(["library-heldout", str(tmp_path / "nope"), "--models", str(out)]) == 2


def test_library_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, run_manifest) -> None:
    a = _run(run_manifest, tmp_path / "runs", "a", "ARbox")
    wide = _run(
        run_manifest, tmp_path / "runs", "wide", "ARbox", extra={"learner": {"prior_width": 0.3}}
    )
    out = tmp_path / "models"
    assert learn_main(["library", str(a), str(a), "--out", str(out)]) == 2
    assert "run 'a' given twice" in capsys.readouterr().err
    assert learn_main(["library", str(a), str(wide), "--out", str(out)]) == 2
    assert "differ in their ATG settings" in capsys.readouterr().err
    assert learn_main(["library", str(a), "--out", str(out), "--budget", "99"]) == 2
    assert "--budget 99" in capsys.readouterr().err
    assert learn_main(["library", str(tmp_path / "nope"), "--out", str(out)]) == 2
    assert not out.exists()
    with pytest.raises(LibraryError, match="no models"):
        load_library(out)


def test_candidates_and_plan_are_fixed_and_seeded() -> None:
    cfg = IdentifyConfig(orbit_candidates=16)
    cands = candidates(cfg, (-0.1, -0.05, -0.08), (0.1, 0.05, 0.2))
    assert len(cands) == 16 + 9 and cands[0] == ("ORBIT", (-math.pi,))
    grasps = [rho for action, rho in cands if action == "GRASP"]
    assert any(rho == pytest.approx((0.0, 0.0, 0.06)) for rho in grasps)
    plan = episode_plan(("A", "B", "C"), 7, seed=1, swap=True)
    assert plan == episode_plan(("A", "B", "C"), 7, seed=1, swap=True)
    assert [p[2] for p in plan] == ["A", "B", "C", "A", "B", "C", "A"]
    assert all(p[3] not in (None, p[2]) for p in plan)
    assert episode_plan(("A", "B", "C"), 7, seed=2, swap=True) != plan


def _cycle_model(sides: list[int]) -> tuple[tuple[str, ...], tuple[ModelEdge, ...]]:
    """A hand-made ORBIT model of a cube with side tags `sides` at +x, +y, -x, -y: eight views
    45 deg apart (single faces, then face pairs read left to right), ORBIT(theta) moving
    round(theta / 45 deg) views on."""
    views = []
    for i, tag in enumerate(sides):
        views.append(f"ARtag:{tag} ARtag:4")
        views.append(f"ARtag:{tag} ARtag:{sides[(i + 1) % 4]} ARtag:4")
    step = math.pi / 4
    edges = []
    for i, s in enumerate(views):
        for k in range(-3, 5):
            theta = math.remainder(k * step, 2 * math.pi)
            edges.append(ModelEdge(s, "ORBIT", views[(i + k) % 8], 10, (theta,), (0.12,)))
    return tuple(views), tuple(edges)


@pytest.mark.slow
def test_a_real_episode_tells_the_cube_from_its_mirror_image_by_their_atgs_alone() -> None:
    # Neither has a ring: each object's filter is over its aspects (as for the sparse cube).
    lib = Library.build(
        {"ARcube": _cycle_model([0, 1, 2, 3]), "ARcube-mirror": _cycle_model([0, 3, 2, 1])}
    )
    rings = RingLibrary(lib, (None, None))
    cfg = IdentifyConfig(actions=("ORBIT",), budget=6, orbit_candidates=16)
    for episode, hidden in enumerate(lib.objects):
        result = run_episode(rings, cfg, episode, seed=11, hidden=hidden, swap_to=None)
        row = result.episode
        assert row["decided"] and row["correct"], row
        assert 0 <= row["actions"] <= 6
        assert result.trace[-1]["belief"][lib.objects.index(hidden)] >= 0.95


def _cycle_ring(sides: list[int]) -> Ring:
    """The ring of _cycle_model's views: single faces 38 deg wide, face pairs 52."""
    views = _cycle_model(sides)[0]
    widths = np.radians([38.0, 52.0] * 4)
    starts = np.concatenate([[0.0], np.cumsum(widths)[:-1]])
    return Ring(views, tuple(float(v) for v in starts), math.radians(1.0))


@pytest.mark.slow
def test_a_real_episode_with_the_ring_state_tells_the_cube_from_its_mirror_image() -> None:
    sides = {"ARcube": [0, 1, 2, 3], "ARcube-mirror": [0, 3, 2, 1]}
    lib = Library.build({o: _cycle_model(v) for o, v in sides.items()})
    rings = RingLibrary(lib, tuple(_cycle_ring(sides[o]) for o in lib.objects))
    cfg = IdentifyConfig(actions=("ORBIT",), budget=6)  # 72 thetas
    for episode, hidden in enumerate(lib.objects):
        result = run_episode(rings, cfg, episode, seed=11, hidden=hidden, swap_to=None)
        row = result.episode
        assert row["decided"] and row["correct"], row
        assert result.trace[-1]["belief"][lib.objects.index(hidden)] >= 0.95


def test_confusion_and_accuracy_curve_from_episodes() -> None:
    from use.report import accuracy_curve, confusion

    episodes = [
        {"episode": 0, "object": "A", "decision": "A", "actions": 2},
        {"episode": 1, "object": "B", "decision": "A", "actions": 1},
    ]
    trace = [
        {"episode": 0, "t": 0, "phase": "start", "map_object": "B"},
        {"episode": 0, "t": 1, "phase": "identify", "map_object": "B"},
        {"episode": 0, "t": 2, "phase": "identify", "map_object": "A"},
        {"episode": 0, "t": 3, "phase": "monitor", "map_object": "B"},  # after the decision
        {"episode": 1, "t": 0, "phase": "start", "map_object": "B"},
        {"episode": 1, "t": 1, "phase": "identify", "map_object": "A"},
    ]
    assert confusion(episodes, ["A", "B"]).tolist() == [[1, 0], [1, 0]]
    # k = 0: episode 1 right (B); k = 1: neither; k >= 2: episode 0 right (its decision holds).
    assert accuracy_curve(episodes, trace, 3).tolist() == [0.5, 0.0, 0.5, 0.5]


def test_episode_recording_has_camera_belief_bars_and_actions(tmp_path) -> None:
    import numpy as np
    import rerun as rr

    from use.episode import EpisodeResult
    from use.recording import write_episode_recording

    rgb = np.zeros((24, 32, 3), dtype=np.uint8)
    trace = [
        {"t": 0, "phase": "start", "action": None, "rho": [], "aspect_before": None,
         "surprise": None},
        {"t": 1, "phase": "identify", "action": "ORBIT", "rho": [0.5], "aspect_before": "a",
         "surprise": 0.1},
    ]  # fmt: skip
    episode = {"episode": 3, "object": "A", "swap_to": None}
    result = EpisodeResult(episode, trace, [(0, rgb, "a", [0.5, 0.5]), (1, rgb, "b", [0.9, 0.1])])
    path = write_episode_recording(tmp_path, result, ["A", "B"])
    assert path.name == "episode-00003.rrd"
    chunks = list(rr.chunk.RrdReader(path).stream())
    entities = {c.entity_path.lstrip("/") for c in chunks}
    assert {"camera", "belief", "log/objects", "log/actions"} <= entities
    assert all(set(c.timeline_names) == {"t"} for c in chunks if not c.is_static)
    assert not [p for p in path.parent.iterdir() if p.name.startswith(".")]


def test_outputs_are_parquet_with_duckdb_views(tmp_path) -> None:
    from analyze.sql import query
    from use.episode import EpisodeResult
    from use.identify import refresh_identify_views, summarise, write_outputs

    episode = {
        "episode": 0, "policy": "infogain", "seed": 5, "object": "A", "decision": "A",
        "decided": True, "correct": True, "actions": 1, "final_belief": [0.97, 0.03],
        "objects": ["A", "B"], "swap_to": None, "flagged": False, "flag_delay": None,
        "monitor_actions": 0, "wall_s_per_action": 0.5,
    }  # fmt: skip
    row = {
        "episode": 0, "t": 1, "phase": "identify", "action": "ORBIT", "rho": [0.5],
        "aspect_before": "a", "aspect_after": "b", "gain": 0.6, "surprise": 0.1,
        "belief": [0.97, 0.03], "true_object": "A", "map_object": "A",
    }  # fmt: skip
    results = [EpisodeResult(episode, [row], [])]
    summary = summarise(results, IdentifyConfig())
    assert summary["accuracy"] == 1.0 and summary["median_actions"] == 1.0
    write_outputs(tmp_path / "identify" / "infogain", results, summary)
    db = tmp_path / "atg.duckdb"
    refresh_identify_views(db, tmp_path / "identify")
    got = query("SELECT object, decision, actions FROM identify_episodes", db).to_pylist()
    assert got == [{"object": "A", "decision": "A", "actions": 1}]
    assert query("SELECT count(*) AS n FROM identify_trace", db).to_pylist() == [{"n": 1}]


@pytest.mark.slow
def test_a_real_swap_to_the_mirror_image_is_flagged_by_the_cusum_monitor() -> None:
    sides = {"ARcube": [0, 1, 2, 3], "ARcube-mirror": [0, 3, 2, 1]}
    lib = Library.build({o: _cycle_model(v) for o, v in sides.items()})
    rings = RingLibrary(lib, tuple(_cycle_ring(sides[o]) for o in lib.objects))
    cfg = IdentifyConfig(actions=("ORBIT",), budget=6, monitor=3, swap=True)
    swapped = run_episode(rings, cfg, 0, seed=11, hidden="ARcube", swap_to="ARcube-mirror").episode
    assert swapped["correct"] and swapped["flagged"] and 1 <= swapped["flag_delay"] <= 3
    plain_cfg = IdentifyConfig(actions=("ORBIT",), budget=6, monitor=3)
    plain = run_episode(rings, plain_cfg, 1, 11, "ARcube", None)
    assert plain.episode["correct"] and not plain.episode["flagged"]
    monitor = [row["cusum"] for row in plain.trace if row["phase"] == "monitor"]
    assert len(monitor) == 3 and max(monitor) <= cfg.cusum_h


def test_identify_config_refuses_bad_settings() -> None:
    with pytest.raises(ValueError, match="cusum_h"):
        IdentifyConfig(cusum_h=0.0)
    with pytest.raises(ValueError, match="orbit_candidates"):
        IdentifyConfig(orbit_candidates=0)
    with pytest.raises(ValueError, match="policy"):
        IdentifyConfig(policy="test")  # the monitor's choice, not an identification policy
    with pytest.raises(ValueError, match="--swap needs --monitor"):
        IdentifyConfig(swap=True)
    with pytest.raises(ValueError, match="place_candidates"):
        IdentifyConfig(place_candidates=0)
    assert len(candidates(IdentifyConfig(orbit_candidates=32), (0, 0, 0), (1, 1, 1))) == 32 + 9
    four = IdentifyConfig(actions=FOUR, orbit_candidates=32, place_candidates=8)
    cands = candidates(four, (0, 0, 0), (1, 1, 1))
    assert len(cands) == 32 + 9 + 1 + 8 and cands[32 + 9] == ("LIFT", ())
    assert cands[-8:] == [("PLACE", (-math.pi + k * math.pi / 4,)) for k in range(8)]


FOUR = ("ORBIT", "GRASP", "LIFT", "PLACE")


def _lift_model(sides: list[int], lifts: bool) -> tuple[tuple[str, ...], tuple[ModelEdge, ...]]:
    """_cycle_model's views, each held by a GRASP at the box's middle; held, LIFT raises the
    cube (`lifts`) or leaves it held (a box too heavy), and PLACE(psi) sets it down as it was."""
    views, edges = _cycle_model(sides)
    more = []
    for v in views:
        held, up = f"{v} | grasp", f"{v} | grasp lifted"
        more += [
            ModelEdge(
                v,
                "GRASP",
                held,
                5,
                (0.0, 0.0, 0.06),
                (0.05, 0.0, 0.0, 0.0, 0.02, 0.0, 0.0, 0.0, 0.06),
            ),
            ModelEdge(held, "RELEASE", v, 5, (), ()),
            ModelEdge(held, "LIFT", up if lifts else held, 5, (), ()),
        ]
        if lifts:
            more.append(ModelEdge(up, "PLACE", v, 5, (0.0,), (1.0,)))
    return views + tuple(f"{v} | grasp" for v in views) + (
        tuple(f"{v} | grasp lifted" for v in views) if lifts else ()
    ), edges + tuple(more)


def test_the_lookahead_values_a_grasp_for_the_lift_it_opens() -> None:
    """Two objects alike in ORBIT and GRASP, told apart only by whether LIFT raises them: with
    LIFT in the action set the GRASP that opens it scores its information, without it nothing
    but ORBIT and GRASP's own (nil) gain count."""
    lib = Library.build({"ARcube": _lift_model([0, 1, 2, 3], True),
                         "ARbox": _lift_model([0, 1, 2, 3], False)})  # fmt: skip
    rings = RingLibrary(lib, (None, None))
    view = "ARtag:0 ARtag:4"
    for actions, first in ((FOUR, "GRASP"), (("ORBIT", "GRASP"), "ORBIT")):
        cfg = IdentifyConfig(actions=actions, orbit_candidates=8)
        cands = candidates(cfg, (-0.1, -0.05, -0.08), (0.1, 0.05, 0.2))
        state = _State(rings, view, cfg.belief, cfg.localise, actions, cands)
        hands_empty = offered(cands, available_actions(actions, False))
        best, gains = state.choose(hands_empty)
        assert hands_empty[best][0] == first, (actions, gains)
        grasps = [g for (a, _), g in zip(hands_empty, gains, strict=True) if a == "GRASP"]
        if "LIFT" in actions:
            # Half a LIFT's information (a fair coin's ln 2) over two actions, times the chance
            # that the GRASP holds (its one edge, less the floor's share).
            assert all(0.9 * math.log(2) / 2 < g <= math.log(2) / 2 for g in grasps), grasps
        else:
            assert max(gains) < 1e-9  # the objects are alike in ORBIT and GRASP


@pytest.mark.slow
def test_a_real_episode_with_lift_and_place_acts_only_as_the_world_offers_and_sets_down() -> None:
    """With the lift set every filter is over aspects; LIFT and RELEASE are the choices while
    holding, PLACE alone while lifted, a lifted cube is set down before the verdict, and the
    same seed gives the same episode (the random policy: it lifts on this seed)."""
    lib = Library.build({"ARcube": _lift_model([0, 1, 2, 3], True),
                         "ARbox": _lift_model([0, 1, 2, 3], False)})  # fmt: skip
    rings = RingLibrary(lib, (None, None))
    cfg = IdentifyConfig(policy="random", actions=FOUR, budget=8, orbit_candidates=8)
    result = run_episode(rings, cfg, 0, seed=13, hidden="ARcube", swap_to=None)
    steps = [r for r in result.trace if r["action"] is not None]
    for r in steps:
        before = r["aspect_before"]
        if before.endswith("| grasp lifted"):
            assert r["action"] == "PLACE", r
        elif before.endswith("| grasp"):
            assert r["action"] in ("LIFT", "RELEASE"), r
        else:
            assert r["action"] in ("ORBIT", "GRASP"), r
    assert [r["action"] for r in steps].count("PLACE") >= 1
    assert "grasp" not in steps[-1]["aspect_after"]  # hands empty at the verdict
    assert run_episode(rings, cfg, 0, seed=13, hidden="ARcube", swap_to=None).trace == result.trace


def test_identify_help_lists_only_the_products_options_each_with_its_default(capsys) -> None:
    from use.__main__ import main as analyze_main

    with pytest.raises(SystemExit):
        analyze_main(["identify", "--help"])
    text = capsys.readouterr().out
    options = sorted({w for w in text.split() if w.startswith("--") and w.strip("-[]")})
    assert options == sorted(
        ["--models", "--objects", "--episodes", "--policy", "--seed", "--budget", "--threshold",
         "--actions", "--monitor", "--swap", "--out", "--db", "--no-recording", "--quiet",
         "--help"]
    )  # fmt: skip
    # All but --help and the on/off flags --swap, --no-recording and --quiet.
    assert text.count("(default:") == len(options) - 4


@pytest.mark.slow
def test_a_real_swap_episode_with_the_post_change_filter_leaves_identification_alone() -> None:
    # The ARcube and the ARbox: the same views (hand-made models), rings of other widths, so
    # the monitor maps the cube's bearing into the box's ring.
    lib = Library.build({o: _cycle_model([0, 1, 2, 3]) for o in ("ARcube", "ARbox")})
    views = _cycle_model([0, 1, 2, 3])[0]
    box_w = np.radians([44.0, 46.0] * 4)
    box = Ring(views, tuple(float(v) for v in np.concatenate([[0.0], np.cumsum(box_w)[:-1]])), 0.02)
    rings = RingLibrary(
        lib, tuple(box if o == "ARbox" else _cycle_ring([0, 1, 2, 3]) for o in lib.objects)
    )
    from use.swap_filter import offsets

    cube = lib.objects.index("ARcube")
    assert offsets(rings, cube)[1 - cube] is not None  # a map: the post-change filter is used
    cfg = IdentifyConfig(actions=("ORBIT",), budget=4, monitor=3, swap=True)
    swapped = run_episode(rings, cfg, 0, seed=11, hidden="ARcube", swap_to="ARbox")
    assert swapped.episode["monitor_actions"] == 3
    assert sum(row["phase"] == "monitor" for row in swapped.trace) == 3
    alone = run_episode(rings, IdentifyConfig(actions=("ORBIT",), budget=4), 0, 11, "ARcube", None)
    assert [row for row in swapped.trace if row["phase"] != "monitor"] == alone.trace
    assert swapped.episode["decision"] == alone.episode["decision"]
