"""`python -m analyze identify`: which catalogue object is in front of the robot? (design §6)

Each episode places a hidden object (seeded) in front of the robot and runs the real simulator
and perception. The robot keeps a belief over (object, aspect) with the library's learned ATGs as
forward models (analyze.belief), picks each action by expected information gain over a fixed
candidate set of (action, rho), or at random among them for the baseline, and stops when one
object reaches the threshold probability (0.95) or at the action budget.

After the decision the robot carries on for --monitor actions (by default chosen to test the
decision: --monitor-policy test with --test-utility posterior; infogain or random) while a
monitor asks whether another object now explains what it sees better than the decided one:
every object keeps its own filter (analyze.belief.object_filters; the ring state's bearing
filters; --swap-filter glr, the default, maps the decided one's into the near twins' rings), and
Page's CUSUM of log p_o(z) - log p_decided(z) flags a swap when it passes `cusum_h` for some
object o (default 4.0, chosen on root seed 0). The older detector (`--detector run`) flags
`surprise_run` transitions in a row with p < `surprise_p` under the decided model alone; both
are recorded (`surprise` and `cusum` in the trace).
With --swap every episode swaps the object for another (seeded) at the decision; the detection
delay is the number of actions after the swap until the flag. Episodes without a swap give the
false-alarm rate.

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

from analyze import ring_belief, swap_filter
from analyze.belief import (
    BeliefConfig,
    Library,
    choose,
    correct,
    cusum_update,
    filter_step,
    initial_belief,
    monitor_belief,
    monitor_weights,
    object_filters,
    object_marginal,
    predict_belief,
    surprise,
)
from analyze.identify_recording import write_episode_recording
from atglab.errors import AtgError, one_line
from atglab.objects import get_object
from atglab.parts import file_metadata, write_bytes_atomic, write_part
from atglab.seeding import Stream, make_rng
from atglab.version import code_version
from atglab.views import DEFAULT_DB, add_views, sql_literal
from collect import WorldDriver
from collect.config import WorldConfig
from collect.settings import parse_actions
from collect.world import World
from learn.forward import COUNTS, PREDICTIVES
from learn.library import DEFAULT_LIBRARY, load_library

POLICIES = ("infogain", "random")
# The monitor's: also "test" (ring state): the candidate with the largest expected CUSUM step
# were the object another one (analyze.ring_belief.monitor_score).
MONITOR_POLICIES = (*POLICIES, "test")
STATES = ("aspect", "ring")
DETECTORS = ("cusum", "run")
GRASP_CANDIDATES = ("grid", "learned", "both")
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
    policy: str = "infogain"
    budget: int = 12  # identification actions at most (RELEASE included)
    threshold: float = 0.95
    actions: tuple[str, ...] = ("ORBIT", "GRASP")
    # thetas evenly over [-pi, pi): 72 (5 deg) since the ring state, whose bearing filter can
    # aim an ORBIT at a boundary a few degrees wide (16 before; 72 did not help the aspect state)
    orbit_candidates: int = 72
    grasp_grid: tuple[int, int, int] = (3, 1, 3)  # rho grid over the GRASP box
    # Which GRASP rhos are candidates: the fixed grid over the box, the means of the library's
    # learned GRASP edges seen >= learned_min_n times (where some model has data; merged within
    # learned_merge m per axis), or both.
    grasp_candidates: str = "grid"
    learned_min_n: int = 2
    learned_merge: float = 0.02
    monitor: int = 0  # actions after the decision, watched for a swap
    # How the monitor's actions are chosen: "infogain" (it checks: the candidate that best tells
    # the decided object from the others, given each object's aspect filter;
    # analyze.belief.monitor_belief) or "random" (the earlier monitor: it has other work to do).
    # Chosen on root seed 0 (session 10): swaps within 3 21/30 vs 16/30, false alarms 2/50 vs
    # 4/50 at h = 4. "test" (ring state only; the default since session 12b): the candidate
    # with the largest expected CUSUM step were another object o now in front of the robot,
    # KL(p_o || p_decided) averaged over the others (analyze.ring_belief.expected_llr); on root
    # seed 0 swaps within 3 27/30 vs 25/30 and false alarms 2/50 vs 5/50 against "infogain".
    # The aspect state needs "infogain" or "random".
    monitor_policy: str = "test"
    swap: bool = False
    # The swap detector: "cusum" flags when another object's CUSUM log-likelihood ratio against
    # the decided one (analyze.belief.cusum_update) passes cusum_h: that object explains the
    # transitions since the decision e^4 ~ 55 times better. 4.0 was chosen on root seed 0's
    # episodes (with and without swaps; docs/objects.md) and reported on another seed. "run"
    # flags `surprise_run` transitions in a row with p < surprise_p under the decided model.
    detector: str = "cusum"
    cusum_h: float = 4.0
    # Ring state: what each other object's CUSUM alternative predicts with. "own": its own
    # bearing filter, shaped by the whole pre-swap history of another object; "restart": a
    # post-change filter started from the decided object's bearing belief mapped into its ring
    # (the swap leaves the bearing where it was), restarted whenever its CUSUM is back at 0;
    # "glr": one such filter per change time since the decision, S_o the largest sum
    # (analyze.swap_filter; objects without a ring or a map keep their own). "glr" is the
    # default since session 13c, with test_utility "posterior" (chosen together on design
    # seeds 20-23: swaps within 3 108/120 against own + linear's 102/120, docs/objects.md).
    swap_filter: str = "glr"
    # Ring state, --monitor-policy test: how an action's evidence against each other object is
    # valued (analyze.ring_belief.TEST_UTILITIES, monitor_score): "posterior" since session
    # 13c, "linear" before.
    test_utility: str = "posterior"
    surprise_p: float = 0.05
    surprise_run: int = 2
    belief: BeliefConfig = field(default_factory=BeliefConfig)
    # The hidden state each object's filter tracks: "ring" (analyze.ring_belief: the bearing phi
    # on the object's aspect ring, where the library has one; the aspect filter for objects
    # without) or "aspect" (analyze.belief: Markov in the aspect, the earlier belief). Chosen on
    # root seed 0: 0.94 against 0.64 (docs/objects.md, session 12).
    state: str = "ring"
    # Ring state only: the weight of the expected information about each object's bearing in
    # the info gain (analyze.ring_belief.expected_info_gain); 0.3 chosen on a hand-made ring pair
    # (tests/test_ring.py) and root seed 0.
    localise: float = 0.3
    # Ring state only: rad of bearing spread per action beyond the measured execution noise
    # (analyze.ring_belief.RingLibrary.extra); 0 chosen on root seed 0 (0.015 and 0.035 rad
    # were no better: fewer swaps found, no more right decisions).
    ring_noise: float = 0.0

    def __post_init__(self) -> None:
        if not self.localise >= 0.0 or not self.ring_noise >= 0.0:
            raise ValueError("localise and ring_noise must be >= 0")
        if self.state not in STATES:
            raise ValueError(f"state must be one of {', '.join(STATES)}, got {self.state!r}")
        if self.policy not in POLICIES:
            raise ValueError(f"policy must be one of {', '.join(POLICIES)}, got {self.policy!r}")
        if self.budget < 1 or self.monitor < 0:
            raise ValueError("budget must be >= 1 and monitor >= 0")
        if not 0.5 < self.threshold < 1.0:
            raise ValueError(f"threshold must be in (0.5, 1), got {self.threshold!r}")
        if self.swap and self.monitor < 1:
            raise ValueError("--swap needs --monitor >= 1 (the actions that watch for it)")
        if not 0.0 < self.surprise_p < 1.0 or self.surprise_run < 1:
            raise ValueError("surprise_p must be in (0, 1) and surprise_run >= 1")
        if self.detector not in DETECTORS:
            raise ValueError(
                f"detector must be one of {', '.join(DETECTORS)}, got {self.detector!r}"
            )
        if self.swap_filter not in swap_filter.SWAP_FILTERS:
            raise ValueError(
                f"swap_filter must be one of {', '.join(swap_filter.SWAP_FILTERS)}, "
                f"got {self.swap_filter!r}"
            )
        if self.test_utility not in ring_belief.TEST_UTILITIES:
            raise ValueError(
                f"test_utility must be one of {', '.join(ring_belief.TEST_UTILITIES)}, "
                f"got {self.test_utility!r}"
            )
        if not self.cusum_h > 0.0:
            raise ValueError(f"cusum_h must be > 0, got {self.cusum_h!r}")
        if self.orbit_candidates < 1:
            raise ValueError(f"orbit_candidates must be >= 1, got {self.orbit_candidates!r}")
        if self.grasp_candidates not in GRASP_CANDIDATES:
            raise ValueError(
                f"grasp_candidates must be one of {', '.join(GRASP_CANDIDATES)}, "
                f"got {self.grasp_candidates!r}"
            )
        if self.learned_min_n < 1 or not self.learned_merge >= 0.0:
            raise ValueError("learned_min_n must be >= 1 and learned_merge >= 0")
        if self.monitor_policy not in MONITOR_POLICIES:
            raise ValueError(
                f"monitor_policy must be one of {', '.join(MONITOR_POLICIES)}, "
                f"got {self.monitor_policy!r}"
            )
        if self.monitor and self.monitor_policy == "test" and self.state != "ring":
            raise ValueError(
                "monitor_policy 'test' needs state 'ring' (its bearing filters): with state "
                "'aspect' give --monitor-policy infogain or random"
            )


def learned_grasps(lib: Library, min_n: int, merge: float) -> list[tuple[float, ...]]:
    """The means of the library's GRASP edges seen >= min_n times, most-seen first, each kept
    only if no kept one lies within `merge` on every axis: the rhos at which some model has
    evidence, so a candidate there is one the models can disagree about for a reason."""
    edges = [
        e
        for out in lib.out
        for edges in out.values()
        for e in edges
        if e.action == "GRASP" and e.n >= min_n
    ]
    edges.sort(key=lambda e: (-e.n, tuple(e.mu), e.aspect_from, e.aspect_to))
    kept: list[tuple[float, ...]] = []
    for e in edges:
        rho = tuple(round(float(v), 4) for v in e.mu)
        if not any(max(abs(a - b) for a, b in zip(rho, k, strict=True)) <= merge for k in kept):
            kept.append(rho)
    return kept


def candidates(
    cfg: IdentifyConfig,
    grasp_low: Sequence[float],
    grasp_high: Sequence[float],
    lib: Library | None = None,
) -> list[tuple[str, tuple[float, ...]]]:
    """The fixed candidate set of (action, rho) the policies choose among (not while grasping).

    The learned GRASP candidates need the library (`lib`); they are clipped into the box."""
    out: list[tuple[str, tuple[float, ...]]] = []
    if "ORBIT" in cfg.actions:
        n = cfg.orbit_candidates
        out += [("ORBIT", (-math.pi + 2 * math.pi * k / n,)) for k in range(n)]
    if "GRASP" in cfg.actions:
        if cfg.grasp_candidates in ("grid", "both"):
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
        if cfg.grasp_candidates in ("learned", "both"):
            if lib is None:
                raise ValueError("learned GRASP candidates need the library")
            lo, hi = np.asarray(grasp_low, float), np.asarray(grasp_high, float)
            for rho in learned_grasps(lib, cfg.learned_min_n, cfg.learned_merge):
                clipped = tuple(float(v) for v in np.clip(rho, lo, hi))
                if ("GRASP", clipped) not in out:
                    out.append(("GRASP", clipped))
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


class _AspectState:
    """analyze.belief's joint (object, aspect) belief, with per-object filters for the monitor."""

    def __init__(self, lib: Library, z: str, cfg: BeliefConfig) -> None:
        self.lib, self.cfg = lib, cfg
        self.b, _ = initial_belief(lib, z, cfg)
        self.filters = object_filters(lib, z, cfg)

    def marginal(self) -> np.ndarray:
        return object_marginal(self.b)

    def choose(self, cands, decided: int | None) -> tuple[int, list[float]]:
        belief = self.b if decided is None else monitor_belief(self.filters, decided)
        return choose(belief, self.lib, cands, self.cfg)

    def update(self, action, rho, z, obj: int) -> tuple[float, np.ndarray]:
        """-log p(z) under object `obj` (before the update), and log p_o(z) per object."""
        surp = surprise(self.b, self.lib, obj, action, rho, z, self.cfg)
        pred = predict_belief(self.b, self.lib, action, rho, self.cfg)
        self.b, _ = correct(pred, self.lib, z, self.cfg)
        self.filters, log_ev = filter_step(self.filters, self.lib, action, rho, z, self.cfg)
        return surp, log_ev


class _RingState:
    """analyze.ring_belief's per-object bearing (or aspect) filters and object weights."""

    def __init__(
        self,
        rl: ring_belief.RingLibrary,
        z: str,
        cfg: BeliefConfig,
        localise: float,
        utility: str = "linear",
        h: float = 4.0,
    ) -> None:
        self.rl, self.cfg, self.localise = rl, cfg, localise
        self.utility, self.h = utility, h
        self.b, _ = ring_belief.initial(rl, z, cfg)
        # GRASP rhos tried since the last ORBIT: from the same place a grasp's outcome repeats
        # (the bearing, not a fresh draw in the aspect, decides it), so a repeat is no new
        # evidence and no candidate; the models' edges would count it again as independent.
        self.tried: set[tuple[float, ...]] = set()
        self.repeat = False
        # The swap monitor's post-change filters (--swap-filter restart|glr), from the decision on.
        self.post: swap_filter.PostChange | None = None

    def start_monitor(self, decided: int, every: bool) -> None:
        self.post = swap_filter.start(self.rl, self.b, decided, self.cfg, every)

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
        self,
        cands,
        decided: int | None,
        test: bool = False,
        stat: np.ndarray | None = None,
        since: np.ndarray | None = None,
    ) -> tuple[int, list[float]]:
        weights = None
        if decided is not None:
            weights = monitor_weights(len(self.b.filters), decided)
        fresh = [i for i, (a, rho) in enumerate(cands) if not (a == "GRASP" and rho in self.tried)]
        fresh = fresh or list(range(len(cands)))
        if test and decided is not None:
            alt = None if self.post is None else self.post.filters
            best, gains = ring_belief.choose_test(
                self.rl,
                self.b,
                [cands[i] for i in fresh],
                self.cfg,
                decided,
                alternatives=alt,
                utility=self.utility,
                stat=stat,
                h=self.h,
                since=since,
            )
        else:
            best, gains = ring_belief.choose(
                self.rl, self.b, [cands[i] for i in fresh], self.cfg, weights, self.localise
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
    lib: Library,
    cfg: IdentifyConfig,
    episode: int,
    seed: int,
    hidden: str,
    swap_to: str | None,
    keep_frames: bool = False,
    rings: ring_belief.RingLibrary | None = None,
) -> EpisodeResult:
    """One identification episode on the simulator (plus its monitor phase). `rings` (the
    library's aspect rings) is needed with cfg.state "ring"."""
    if cfg.state == "ring" and rings is None:
        raise ValueError("the ring state needs the library's rings")
    if cfg.state == "aspect":
        rings = None
    box = WorldConfig()
    cands = candidates(cfg, box.grasp_low, box.grasp_high, lib)
    rng = make_rng(seed, Stream.IDENTIFY)
    robot = _Robot(hidden, seed)
    bcfg = cfg.belief
    if rings is not None:
        state: _AspectState | _RingState = _RingState(
            rings, robot.aspect, bcfg, cfg.localise, cfg.test_utility, cfg.cusum_h
        )
    else:
        state = _AspectState(lib, robot.aspect, bcfg)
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
        policy: str,
        decided: int | None = None,
        stat: np.ndarray | None = None,
        since: np.ndarray | None = None,
    ) -> tuple[str, tuple[float, ...], float | None]:
        if robot.world.grasping:
            return "RELEASE", (), None
        if policy == "random":
            types = sorted({a for a, _ in cands})
            kind = types[int(rng.integers(len(types)))]
            of_kind = [c for c in cands if c[0] == kind]
            action, rho = of_kind[int(rng.integers(len(of_kind)))]
            return action, rho, None
        # Identifying: the joint belief; monitoring: the decided object against the others,
        # each in the aspect (or bearing) its own filter believes.
        if policy == "test":
            assert isinstance(state, _RingState)
            best, gains = state.choose(cands, decided, test=True, stat=stat, since=since)
        else:
            best, gains = state.choose(cands, decided)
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
    run, flag_delay = 0, None
    threshold = -math.log(cfg.surprise_p)
    stat = np.zeros(len(lib.objects))
    # The log-likelihood ratio of each object against the decided one since the decision (its
    # own filter's), for the test monitor's "posterior" weights.
    since = np.zeros(len(lib.objects))
    if cfg.monitor and cfg.swap_filter != "own" and isinstance(state, _RingState):
        state.start_monitor(decision, every=cfg.swap_filter == "glr")
    for m in range(1, cfg.monitor + 1):
        action, rho, _ = pick(cfg.monitor_policy, decision, stat, since)
        before = robot.aspect
        robot.act(action, rho)
        surp, log_ev = state.update(action, rho, robot.aspect, decision)
        stat = cusum_update(stat, log_ev, decision)
        since = since + log_ev - log_ev[decision]
        if isinstance(state, _RingState):
            stat = state.monitor_stat(stat)
        t += 1
        record(t, "monitor", action, rho, before, None, surp, current, float(stat.max()))
        run = run + 1 if surp > threshold else 0
        alarm = stat.max() > cfg.cusum_h if cfg.detector == "cusum" else run >= cfg.surprise_run
        if flag_delay is None and alarm:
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
        "detector": cfg.detector,
        "cusum_h": cfg.cusum_h,
        "swap_filter": cfg.swap_filter,
        "test_utility": cfg.test_utility,
        "surprise_p": cfg.surprise_p,
        "surprise_run": cfg.surprise_run,
        "predictive": cfg.belief.predictive,
        "counts": cfg.belief.counts,
        "concentration": cfg.belief.concentration,
        "orbit_candidates": cfg.orbit_candidates,
        "grasp_candidates": cfg.grasp_candidates,
        "monitor": cfg.monitor,
        "monitor_policy": cfg.monitor_policy,
        "state": cfg.state,
        "localise": cfg.localise,
        "ring_noise": cfg.ring_noise,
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
    defaults = IdentifyConfig()
    parser = subparsers.add_parser(
        "identify",
        help="identify hidden objects with the learned ATGs (belief space, info gain)",
        description=__doc__.split("\n")[0],
    )
    parser.add_argument("--models", type=Path, default=DEFAULT_LIBRARY)
    parser.add_argument(
        "--objects", nargs="+", default=None, help="objects to identify among (default: all)"
    )
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--policy", choices=POLICIES, default=defaults.policy)
    parser.add_argument("--seed", type=int, default=0, help="root seed of the episode plan")
    parser.add_argument(
        "--budget", type=int, default=defaults.budget, help="identification actions at most"
    )
    parser.add_argument("--threshold", type=float, default=defaults.threshold)
    parser.add_argument(
        "--actions",
        default=",".join(a.lower() for a in defaults.actions),
        help="orbit or orbit,grasp",
    )
    parser.add_argument(
        "--monitor", type=int, default=defaults.monitor, help="actions watched after deciding"
    )
    parser.add_argument("--swap", action="store_true", help="swap the object at the decision")
    parser.add_argument(
        "--predictive",
        choices=PREDICTIVES,
        default=defaults.belief.predictive,
        help="edge density: student (posterior predictive, default) or plugin (fitted Gaussian)",
    )
    parser.add_argument(
        "--counts",
        choices=COUNTS,
        default=defaults.belief.counts,
        help="outcome counts: plugin (ratios n/N) or dirichlet (their posterior, honest when N "
        "is small)",
    )
    parser.add_argument(
        "--concentration",
        type=float,
        default=defaults.belief.concentration,
        help="total Dirichlet prior concentration over an (aspect, action)'s outcomes",
    )
    parser.add_argument(
        "--orbit-candidates",
        type=int,
        default=defaults.orbit_candidates,
        help="ORBIT thetas evenly over [-pi, pi)",
    )
    parser.add_argument(
        "--grasp-candidates",
        choices=GRASP_CANDIDATES,
        default=defaults.grasp_candidates,
        help="GRASP rhos: the fixed grid, the library's learned GRASP edge means, or both",
    )
    parser.add_argument(
        "--monitor-policy",
        choices=MONITOR_POLICIES,
        default=defaults.monitor_policy,
        help="the monitor's actions: random, infogain (decided object against the others), or "
        "test (the largest expected CUSUM step were the object another one; ring state)",
    )
    parser.add_argument(
        "--state",
        choices=STATES,
        default=defaults.state,
        help="each object's filter: aspect (Markov in the aspect) or ring (the bearing on the "
        "object's learned aspect ring, where it has one)",
    )
    parser.add_argument(
        "--localise",
        type=float,
        default=defaults.localise,
        help="ring state: weight of the information about the bearing in the info gain",
    )
    parser.add_argument(
        "--ring-noise",
        type=float,
        default=defaults.ring_noise,
        help="ring state: rad of bearing spread per action beyond the execution noise",
    )
    parser.add_argument(
        "--detector", choices=DETECTORS, default=defaults.detector, help="swap detector"
    )
    parser.add_argument(
        "--cusum-threshold",
        type=float,
        default=defaults.cusum_h,
        help=f"CUSUM log-likelihood ratio that flags a swap (default {defaults.cusum_h})",
    )
    parser.add_argument(
        "--swap-filter",
        choices=swap_filter.SWAP_FILTERS,
        default=defaults.swap_filter,
        help="ring state: each other object's CUSUM alternative predicts with its own filter, "
        "with one started from the decided object's bearing at the decision and restarted "
        "whenever its CUSUM is back at 0 (restart), or with one per change time (glr, default)",
    )
    parser.add_argument(
        "--test-utility",
        choices=ring_belief.TEST_UTILITIES,
        default=defaults.test_utility,
        help="--monitor-policy test: each other object's KL weighted half by its weight, half "
        "uniformly (linear), with the uniform half reweighted by its evidence since the "
        "decision (posterior, default), its CUSUM's expected progress to the alarm (progress), "
        "log(1 + KL) (log), the smallest KL (maxmin), or the expected step under a blurred "
        "bearing (robust)",
    )
    parser.add_argument("--out", type=Path, default=None, help=f"default {DEFAULT_ROOT}/POLICY")
    parser.add_argument("--db", type=Path, default=DEFAULT_DB)
    parser.add_argument("--no-recording", dest="recording", action="store_false")
    parser.add_argument("--quiet", action="store_true")
    parser.set_defaults(run=_run)


def _grasp_volume() -> float:
    """The GRASP box's volume (m^3), over which the "dirichlet" counts spread unseen outcomes."""
    box = WorldConfig()
    return float(np.prod(np.subtract(box.grasp_high, box.grasp_low)))


def _run(args) -> int:
    try:
        cfg = IdentifyConfig(
            policy=args.policy,
            budget=args.budget,
            threshold=args.threshold,
            actions=parse_actions(args.actions),
            monitor=args.monitor,
            swap=args.swap,
            orbit_candidates=args.orbit_candidates,
            grasp_candidates=args.grasp_candidates,
            monitor_policy=args.monitor_policy,
            detector=args.detector,
            cusum_h=args.cusum_threshold,
            swap_filter=args.swap_filter,
            test_utility=args.test_utility,
            state=args.state,
            localise=args.localise,
            ring_noise=args.ring_noise,
            belief=BeliefConfig(
                predictive=args.predictive,
                counts=args.counts,
                concentration=args.concentration,
                grasp_volume=_grasp_volume(),
            ),
        )
    except ValueError as exc:
        raise AtgError(one_line(exc)) from None
    if args.episodes < 1 or args.seed < 0:
        raise AtgError("--episodes must be >= 1 and --seed >= 0")
    # A LibraryError or CatalogueError is an AtgError: the dispatcher makes it one line, exit 2.
    models = load_library(args.models, args.objects)
    for name in models:
        get_object(name)  # a model of an object the catalogue no longer has cannot be placed
    if args.swap and len(models) < 2:
        raise AtgError("--swap needs at least two objects")
    lib = Library.build({o: (tuple(a for a, _ in m.aspects), m.edges) for o, m in models.items()})
    rings = ring_belief.RingLibrary(
        lib, tuple(models[o].ring for o in lib.objects), extra=cfg.ring_noise
    )
    if not args.quiet:
        for o in lib.objects:
            print(f"{o}: {models[o].ring_note}")
    out = args.out or DEFAULT_ROOT / cfg.policy
    plan = episode_plan(lib.objects, args.episodes, args.seed, cfg.swap)
    results = []
    for episode, seed, hidden, swap_to in plan:
        result = run_episode(
            lib, cfg, episode, seed, hidden, swap_to, keep_frames=args.recording, rings=rings
        )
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
