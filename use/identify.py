"""`python -m use identify`: which catalogue object is in front of the robot? (docs/objects.md)

Each episode places a hidden object (seeded) in front of the robot and runs the real simulator
and perception. Every object keeps its own filter (use.ring_belief): over the robot's
bearing on the object's learned aspect ring, or, for an object without a ring, over its aspects
with its learned ATG as the forward model; the filters' evidence weighs the objects. The robot
picks each action by expected information gain over a fixed candidate set of (action, rho), or
at random among them for the baseline (--policy random), and stops when one object reaches the
threshold probability (0.95) or at the action budget.

After the decision the robot carries on for --monitor actions, each chosen to test the decision
(use.ring_belief.choose_test), while a monitor asks whether another object now explains
what it sees better than the decided one: Page's CUSUM of log p_o(z) - log p_decided(z), with
o's post-change filters mapped from the decided object's bearing (use.swap_filter), flags a
swap when it passes `cusum_h` for some object o. The surprise -log p_decided(z) and the CUSUM
are recorded in the trace. With --swap every episode swaps the object for another (seeded) at
the decision; the detection delay is the number of actions after the swap until the flag.
Episodes without a swap give the false-alarm rate.

Outputs under --out: episodes/ and belief_trace/ (Parquet parts), summary.json, one Rerun
recording per episode (camera image, aspect and belief bars), and DuckDB views
`identify_episodes` and `identify_trace` over every identification folder next to it.
"""

from __future__ import annotations

import dataclasses
import glob
import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa

from atglab.cli import add_options, from_args, option
from atglab.errors import AtgError
from atglab.objects import get_object
from atglab.parts import file_metadata, write_bytes_atomic, write_part
from atglab.seeding import Stream, make_rng
from atglab.version import code_version
from atglab.views import DEFAULT_DB, add_views, sql_literal
from collect import WorldDriver
from collect.config import WorldConfig
from collect.settings import action_set, action_set_text
from collect.world import World
from learn.library import DEFAULT_LIBRARY, load_library
from use import ring_belief, swap_filter
from use.belief import BeliefConfig, Library, cusum_update
from use.recording import write_episode_recording

POLICIES = ("infogain", "random")  # random: the baseline
DEFAULT_ROOT = Path("data/identify")

EPISODES = pa.schema(
    [
        ("episode", pa.int64()),
        ("policy", pa.string()),
        ("seed", pa.int64()),
        ("object", pa.string()),  # the hidden object
        ("decision", pa.string()),  # the most probable object when the episode stopped
        ("decided", pa.bool_()),  # it reached the threshold (else the budget ended it)
        ("correct", pa.bool_()),
        ("actions", pa.int64()),  # actions until the decision
        ("final_belief", pa.list_(pa.float64())),  # per object, in `objects` order
        ("objects", pa.list_(pa.string())),
        ("swap_to", pa.string()),  # null without a swap
        ("flagged", pa.bool_()),  # the monitor flagged a swap
        ("flag_delay", pa.int64()),  # actions after the decision (the swap) until the flag
        ("monitor_actions", pa.int64()),
        ("wall_s_per_action", pa.float64()),  # wall time per executed action, incl. choosing
    ]
)
TRACE = pa.schema(
    [
        ("episode", pa.int64()),
        ("t", pa.int64()),  # 0 = the first view, k = after the k-th action
        ("phase", pa.string()),  # start | identify | monitor
        ("action", pa.string()),
        ("rho", pa.list_(pa.float64())),
        ("aspect_before", pa.string()),
        ("aspect_after", pa.string()),
        ("gain", pa.float64()),  # expected information gain of the chosen action (nats)
        ("surprise", pa.float64()),  # -log p(z) under the decided/most probable object's model
        # Monitor only: the largest CUSUM of log p_o(z) - log p_decided(z) over the other objects.
        ("cusum", pa.float64()),
        ("belief", pa.list_(pa.float64())),  # object marginal after this step
        ("true_object", pa.string()),
        ("map_object", pa.string()),
    ]
)


@dataclass(frozen=True)
class IdentifyConfig:
    """An identification: the `option` fields are the flags of `python -m use identify`."""

    policy: str = option(
        "infogain", "expected information gain, or the random baseline", choices=POLICIES
    )
    budget: int = option(12, "identification actions at most (RELEASE included)")
    threshold: float = option(0.95, "object probability that decides")
    actions: tuple[str, ...] = option(
        ("ORBIT", "GRASP"),
        "action set: ORBIT only, or ORBIT and GRASP",
        type=action_set,
        text=action_set_text,
        metavar="{orbit|orbit,grasp}",
    )
    # thetas evenly over [-pi, pi): 72 (5 deg), so the bearing filter can aim an ORBIT at a
    # boundary a few degrees wide (on root seed 0, 0.94 against 0.78 with 16; docs/objects.md)
    orbit_candidates: int = 72
    grasp_grid: tuple[int, int, int] = (3, 1, 3)  # rho grid over the GRASP box
    monitor: int = option(0, "actions watched for a swap after deciding")
    swap: bool = option(False, "swap the object at the decision (needs --monitor >= 1)")
    # The CUSUM log-likelihood ratio against the decided object (use.belief.cusum_update)
    # that flags a swap: that object explains the transitions since the decision e^4 ~ 55 times
    # better. Chosen on root seed 0's episodes with and without swaps (docs/objects.md).
    cusum_h: float = 4.0
    belief: BeliefConfig = field(default_factory=BeliefConfig)
    # The weight of the expected information about each object's bearing in the info gain
    # (use.ring_belief.expected_info_gain); 0.3 chosen on a hand-made ring pair
    # (tests/test_ring.py) and root seed 0 (0.94 against 0.84 without).
    localise: float = 0.3

    def __post_init__(self) -> None:
        if not self.localise >= 0.0:
            raise ValueError("localise must be >= 0")
        if self.policy not in POLICIES:
            raise ValueError(f"policy must be one of {', '.join(POLICIES)}, got {self.policy!r}")
        if self.budget < 1 or self.monitor < 0:
            raise ValueError("budget must be >= 1 and monitor >= 0")
        if not 0.5 < self.threshold < 1.0:
            raise ValueError(f"threshold must be in (0.5, 1), got {self.threshold!r}")
        if self.swap and self.monitor < 1:
            raise ValueError("--swap needs --monitor >= 1 (the actions that watch for it)")
        if not self.cusum_h > 0.0:
            raise ValueError(f"cusum_h must be > 0, got {self.cusum_h!r}")
        if self.orbit_candidates < 1:
            raise ValueError(f"orbit_candidates must be >= 1, got {self.orbit_candidates!r}")


def candidates(
    cfg: IdentifyConfig, grasp_low: Sequence[float], grasp_high: Sequence[float]
) -> list[tuple[str, tuple[float, ...]]]:
    """The fixed candidate set of (action, rho) the policies choose among (not while grasping):
    ORBIT thetas evenly over the turn, GRASP rhos on a grid over the box (on root seed 0 the
    library's learned GRASP edge means as candidates changed nothing: docs/objects.md)."""
    out: list[tuple[str, tuple[float, ...]]] = []
    if "ORBIT" in cfg.actions:
        n = cfg.orbit_candidates
        out += [("ORBIT", (-math.pi + 2 * math.pi * k / n,)) for k in range(n)]
    if "GRASP" in cfg.actions:
        axes = [
            np.linspace(lo, hi, k) if k > 1 else np.array([(lo + hi) / 2])
            for lo, hi, k in zip(grasp_low, grasp_high, cfg.grasp_grid, strict=True)
        ]
        out += [
            ("GRASP", (float(x), float(y), float(z)))
            for x in axes[0]
            for y in axes[1]
            for z in axes[2]
        ]
    return out


class _Robot(WorldDriver):
    """The collector's world driver on the hidden object, which an episode may swap."""

    def __init__(self, obj: str, seed: int) -> None:
        super().__init__(World(WorldConfig(object=obj), seed=seed))
        self.look()

    @property
    def rgb(self) -> np.ndarray | None:
        """The latest camera image, as the robot saw it (sensor noise included)."""
        return None if self.observation is None else self.observation.rgb

    def swap(self, obj: str) -> None:
        """Put object `obj` where the current one is, in the same state, robot and all."""
        state = self.world.get_state()
        world = World(dataclasses.replace(self.world.config, object=obj), seed=self.world.seed)
        world.set_state(state)
        self.world.close()
        self.world = world


class _State:
    """use.ring_belief's per-object bearing (or aspect) filters and object weights."""

    def __init__(self, rl: ring_belief.RingLibrary, z: str, cfg: BeliefConfig, localise: float):
        self.rl, self.cfg, self.localise = rl, cfg, localise
        self.b, _ = ring_belief.initial(rl, z, cfg)
        # GRASP rhos tried since the last ORBIT: from the same place a grasp's outcome repeats
        # (the bearing, not a fresh draw in the aspect, decides it), so a repeat is no new
        # evidence and no candidate; the models' edges would count it again as independent.
        self.tried: set[tuple[float, ...]] = set()
        self.repeat = False
        # The swap monitor's post-change filters, from the decision on.
        self.post: swap_filter.PostChange | None = None

    def start_monitor(self, decided: int) -> None:
        self.post = swap_filter.start(self.rl, self.b, decided, self.cfg)

    def monitor_stat(self, stat: np.ndarray) -> np.ndarray:
        """The CUSUM with the mapped objects' entries from their post-change filters (then
        their next change-time hypothesis, from the decided object's filter now)."""
        if self.post is None:
            return stat
        stat = swap_filter.statistic(self.post, stat)
        self.post = swap_filter.renew(self.post, self.b, self.cfg)
        return stat

    def marginal(self) -> np.ndarray:
        return self.b.weights

    def choose(
        self, cands, decided: int | None = None, since: np.ndarray | None = None
    ) -> tuple[int, list[float]]:
        """Identifying (`decided` None): the largest expected information gain; monitoring:
        the candidate that best tests the decided object (`since`: each object's
        log-likelihood ratio against it since the decision)."""
        fresh = [i for i, (a, rho) in enumerate(cands) if not (a == "GRASP" and rho in self.tried)]
        fresh = fresh or list(range(len(cands)))
        if decided is not None:
            alt = None if self.post is None else self.post.filters
            best, gains = ring_belief.choose_test(
                self.rl, self.b, [cands[i] for i in fresh], self.cfg, decided, since, alt
            )
        else:
            best, gains = ring_belief.choose(
                self.rl, self.b, [cands[i] for i in fresh], self.cfg, None, self.localise
            )
        every = [0.0] * len(cands)
        for i, g in zip(fresh, gains, strict=True):
            every[i] = g
        return fresh[best], every

    def update(self, action, rho, z, obj: int) -> tuple[float, np.ndarray]:
        if action == "ORBIT":
            self.tried.clear()
            self.repeat = False
        elif action == "GRASP":
            self.repeat = tuple(rho) in self.tried
            self.tried.add(tuple(rho))
        evidence = not self.repeat  # a repeated GRASP and its RELEASE
        self.b, log_ev = ring_belief.step(
            self.rl, self.b, action, rho, z, self.cfg, evidence=evidence
        )
        if action == "RELEASE":
            self.repeat = False
        if not evidence:  # nor evidence for the swap monitor's CUSUM
            log_ev = np.zeros_like(log_ev)
        if self.post is not None:  # the mapped objects' post-change filters (monitor_stat)
            self.post = swap_filter.advance(
                self.rl, self.post, action, rho, z, self.cfg, log_ev, evidence
            )
        return -float(log_ev[obj]), log_ev


@dataclass
class EpisodeResult:
    episode: dict
    trace: list[dict]
    frames: list[tuple[int, np.ndarray, str, list[float]]]  # for the recording


def run_episode(
    rings: ring_belief.RingLibrary,
    cfg: IdentifyConfig,
    episode: int,
    seed: int,
    hidden: str,
    swap_to: str | None,
    keep_frames: bool = False,
) -> EpisodeResult:
    """One identification episode on the simulator (plus its monitor phase), with the library
    and its aspect rings (`rings.lib`; None for an object without a ring)."""

    lib = rings.lib
    box = WorldConfig()
    cands = candidates(cfg, box.grasp_low, box.grasp_high)
    rng = make_rng(seed, Stream.IDENTIFY)
    robot = _Robot(hidden, seed)
    state = _State(rings, robot.aspect, cfg.belief, cfg.localise)
    trace: list[dict] = []
    frames: list[tuple[int, np.ndarray, str, list[float]]] = []

    def record(t, phase, action, rho, before, gain, surp, true_obj, cusum=None):
        p = state.marginal()
        trace.append(
            {
                "episode": episode,
                "t": t,
                "phase": phase,
                "action": action,
                "rho": [float(v) for v in rho],
                "aspect_before": before,
                "aspect_after": robot.aspect,
                "gain": gain,
                "surprise": surp,
                "cusum": cusum,
                "belief": p.tolist(),
                "true_object": true_obj,
                "map_object": lib.objects[int(np.argmax(p))],
            }
        )
        if keep_frames and robot.rgb is not None:
            frames.append((t, robot.rgb, robot.aspect, p.tolist()))

    def pick(
        policy: str, decided: int | None = None, since: np.ndarray | None = None
    ) -> tuple[str, tuple[float, ...], float | None]:
        if robot.world.grasping:
            return "RELEASE", (), None
        if policy == "random":
            types = sorted({a for a, _ in cands})
            kind = types[int(rng.integers(len(types)))]
            of_kind = [c for c in cands if c[0] == kind]
            action, rho = of_kind[int(rng.integers(len(of_kind)))]
            return action, rho, None
        # Identifying: information about the object (and its bearing); monitoring: the decided
        # object against the others, each in the bearing (or aspect) its own filter believes.
        best, gains = state.choose(cands, decided, since)
        return cands[best][0], cands[best][1], float(gains[best])

    record(0, "start", None, (), None, None, None, hidden)
    started = time.perf_counter()
    t = 0
    while t < cfg.budget and state.marginal().max() < cfg.threshold:
        action, rho, gain = pick(cfg.policy)
        before = robot.aspect
        map_obj = int(np.argmax(state.marginal()))
        robot.act(action, rho)
        surp, _ = state.update(action, rho, robot.aspect, map_obj)
        t += 1
        record(t, "identify", action, rho, before, gain, surp, hidden)
    # A held object is released before the verdict is acted on (and before any swap).
    while robot.world.grasping:
        before = robot.aspect
        robot.act("RELEASE", ())
        state.update("RELEASE", (), robot.aspect, int(np.argmax(state.marginal())))
        t += 1
        record(t, "identify", "RELEASE", (), before, None, None, hidden)
    identify_actions = t
    p = state.marginal()
    decision = int(np.argmax(p))
    current = hidden
    if swap_to is not None:
        robot.swap(swap_to)
        current = swap_to
    flag_delay = None
    stat = np.zeros(len(lib.objects))
    # The log-likelihood ratio of each object against the decided one since the decision (its
    # own filter's), for the test monitor's posterior weights.
    since = np.zeros(len(lib.objects))
    if cfg.monitor:
        state.start_monitor(decision)
    for m in range(1, cfg.monitor + 1):
        action, rho, _ = pick("test", decision, since)
        before = robot.aspect
        robot.act(action, rho)
        surp, log_ev = state.update(action, rho, robot.aspect, decision)
        stat = state.monitor_stat(cusum_update(stat, log_ev, decision))
        since = since + log_ev - log_ev[decision]
        t += 1
        record(t, "monitor", action, rho, before, None, surp, current, float(stat.max()))
        if flag_delay is None and stat.max() > cfg.cusum_h:
            flag_delay = m
    wall = (time.perf_counter() - started) / max(t, 1)
    robot.close()
    row = {
        "episode": episode,
        "policy": cfg.policy,
        "seed": seed,
        "object": hidden,
        "decision": lib.objects[decision],
        "decided": bool(p.max() >= cfg.threshold),
        "correct": lib.objects[decision] == hidden,
        "actions": identify_actions,
        "final_belief": p.tolist(),
        "objects": list(lib.objects),
        "swap_to": swap_to,
        "flagged": flag_delay is not None,
        "flag_delay": flag_delay,
        "monitor_actions": cfg.monitor,
        "wall_s_per_action": wall,
    }
    return EpisodeResult(row, trace, frames)


def episode_plan(
    objects: Sequence[str], episodes: int, seed: int, swap: bool
) -> list[tuple[int, int, str, str | None]]:
    """(episode, world seed, hidden object, swap-to) for each episode: objects in turn, so each
    gets episodes // len(objects) or one more; world seeds and swap partners from the seed."""
    rng = make_rng(seed, Stream.IDENTIFY, 0)
    plan = []
    for k in range(episodes):
        hidden = objects[k % len(objects)]
        world_seed = int(rng.integers(0, 2**31))
        other = None
        if swap:
            others = [o for o in objects if o != hidden]
            other = others[int(rng.integers(len(others)))]
        plan.append((k, world_seed, hidden, other))
    return plan


def write_outputs(out: Path, results: list[EpisodeResult], summary: dict) -> None:
    meta = file_metadata(code_version(), {"summary": json.dumps(summary, sort_keys=True)})
    episodes = pa.Table.from_pylist([r.episode for r in results], schema=EPISODES)
    trace = pa.Table.from_pylist([row for r in results for row in r.trace], schema=TRACE)
    write_part(out, "episodes", 0, episodes, meta, schema=EPISODES)
    write_part(out, "belief_trace", 0, trace, meta, schema=TRACE)
    write_bytes_atomic(out / "summary.json", (json.dumps(summary, indent=2) + "\n").encode())


def summarise(results: list[EpisodeResult], cfg: IdentifyConfig) -> dict:
    rows = [r.episode for r in results]
    n = len(rows)
    actions = [r["actions"] for r in rows]
    out = {
        "policy": cfg.policy,
        "episodes": n,
        "accuracy": sum(r["correct"] for r in rows) / n if n else None,
        "decided": sum(r["decided"] for r in rows),
        "median_actions": float(np.median(actions)) if n else None,
        "mean_actions": float(np.mean(actions)) if n else None,
        "wall_s_per_action": (
            float(np.median([r["wall_s_per_action"] for r in rows])) if n else None
        ),
        "threshold": cfg.threshold,
        "budget": cfg.budget,
        "actions": list(cfg.actions),
        "cusum_h": cfg.cusum_h,
        "orbit_candidates": cfg.orbit_candidates,
        "monitor": cfg.monitor,
        "localise": cfg.localise,
    }
    if cfg.monitor:
        swapped = [r for r in rows if r["swap_to"] is not None]
        plain = [r for r in rows if r["swap_to"] is None]
        if swapped:
            delays = [r["flag_delay"] for r in swapped if r["flagged"]]
            out["swap_episodes"] = len(swapped)
            out["swaps_flagged"] = len(delays)
            out["swaps_flagged_within_3"] = sum(d <= 3 for d in delays)
            out["median_flag_delay"] = float(np.median(delays)) if delays else None
        if plain:
            out["no_swap_episodes"] = len(plain)
            out["false_alarms"] = sum(r["flagged"] for r in plain)
    return out


def refresh_identify_views(db_path: Path, root: Path) -> None:
    """DuckDB views over every identification folder under `root` (next to the run views)."""
    root = Path(root).resolve()
    views = {}
    for view, table in (("identify_episodes", "episodes"), ("identify_trace", "belief_trace")):
        pattern = f"{root.as_posix()}/*/{table}/*.parquet"
        if glob.glob(pattern):
            views[view] = (
                f"SELECT * FROM read_parquet({sql_literal(pattern)}, union_by_name = true, "
                "filename = true)"
            )
    if views:
        add_views(Path(db_path), root, views)


def add_command(subparsers) -> None:
    parser = subparsers.add_parser(
        "identify",
        help="identify hidden objects with the learned ATGs (belief space, info gain)",
        description=__doc__.split("\n")[0],
    )
    parser.add_argument(
        "--models", type=Path, default=DEFAULT_LIBRARY, help="the library (python -m learn library)"
    )
    parser.add_argument(
        "--objects", nargs="+", default=None, help="objects to identify among (default: all)"
    )
    parser.add_argument("--episodes", type=int, default=10, help="episodes")
    parser.add_argument("--seed", type=int, default=0, help="root seed of the episode plan")
    add_options(parser, IdentifyConfig)
    parser.add_argument(
        "--out", type=Path, default=None, help=f"output folder (default: {DEFAULT_ROOT}/POLICY)"
    )
    parser.add_argument(
        "--db", type=Path, default=DEFAULT_DB, help="DuckDB file for the identify_* views"
    )
    parser.add_argument(
        "--no-recording",
        dest="recording",
        action="store_false",
        help="skip the Rerun recordings (one per episode)",
    )
    parser.add_argument("--quiet", action="store_true", help="no ring notes or episode lines")
    parser.set_defaults(run=_run)


def _run(args) -> int:
    cfg = from_args(IdentifyConfig, args)
    if args.episodes < 1 or args.seed < 0:
        raise AtgError("--episodes must be >= 1 and --seed >= 0")
    # A LibraryError or CatalogueError is an AtgError: the dispatcher makes it one line, exit 2.
    models = load_library(args.models, args.objects)
    for name in models:
        get_object(name)  # a model of an object the catalogue no longer has cannot be placed
    if args.swap and len(models) < 2:
        raise AtgError("--swap needs at least two objects")
    lib = Library.build({o: (tuple(a for a, _ in m.aspects), m.edges) for o, m in models.items()})
    rings = ring_belief.RingLibrary(lib, tuple(models[o].ring for o in lib.objects))
    if not args.quiet:
        for o in lib.objects:
            print(f"{o}: {models[o].ring_note}")
    out = args.out or DEFAULT_ROOT / cfg.policy
    plan = episode_plan(lib.objects, args.episodes, args.seed, cfg.swap)
    results = []
    for episode, seed, hidden, swap_to in plan:
        result = run_episode(rings, cfg, episode, seed, hidden, swap_to, keep_frames=args.recording)
        results.append(result)
        if args.recording:
            write_episode_recording(out, result, lib.objects)
        if not args.quiet:
            e = result.episode
            print(
                f"episode {episode}: {hidden} -> {e['decision']} "
                f"({'ok' if e['correct'] else 'WRONG'}) in {e['actions']} actions"
                + (f", swap to {swap_to}: flagged after {e['flag_delay']}" if swap_to else "")
                + (f", false alarm at {e['flag_delay']}" if not swap_to and e["flagged"] else ""),
                flush=True,
            )
    summary = summarise(results, cfg)
    summary["objects"] = list(lib.objects)
    summary["seed"] = args.seed
    summary["models"] = {o: m.run_id for o, m in models.items()}
    write_outputs(out, results, summary)
    refresh_identify_views(args.db, out.parent)
    print(json.dumps(summary, indent=2))
    return 0
