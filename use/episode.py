"""One identification episode on the simulator: the hidden object in front of the robot, the
objects' filters, the actions chosen until a decision, and the monitor after it (use/identify.py
runs the episodes and writes what they give).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from atglab.cli import option
from atglab.seeding import Stream, make_rng
from collect import WorldDriver
from collect.config import WorldConfig
from collect.settings import action_set, action_set_text
from collect.world import World
from learn import available_actions
from use import ring_belief, swap_filter
from use.belief import BeliefConfig, cusum_update, first_best
from use.goals import parse_aspect

POLICIES = ("infogain", "random")  # random: the baseline
GATES = {"GRASP": "LIFT", "LIFT": "PLACE"}  # an action whose outcome can open the next
LOOKAHEAD_MIN_P = 1e-3  # outcomes less likely than this are left out of the lookahead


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
        "action set: ORBIT only, ORBIT and GRASP, or with LIFT and PLACE (filters over aspects)",
        type=action_set,
        text=action_set_text,
        metavar="{orbit|orbit,grasp|orbit,grasp,lift,place}",
    )
    # thetas evenly over [-pi, pi): 72 (5 deg), so the bearing filter can aim an ORBIT at a
    # boundary a few degrees wide (on root seed 0, 0.94 against 0.78 with 16; docs/objects.md)
    orbit_candidates: int = 72
    grasp_grid: tuple[int, int, int] = (3, 1, 3)  # rho grid over the GRASP box
    # With PLACE, psi at as many points evenly over [-pi, pi), the learner's domain for it.
    place_candidates: int = 24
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
        if self.orbit_candidates < 1 or self.place_candidates < 1:
            raise ValueError("orbit_candidates and place_candidates must be >= 1")


def candidates(
    cfg: IdentifyConfig, grasp_low: Sequence[float], grasp_high: Sequence[float]
) -> list[tuple[str, tuple[float, ...]]]:
    """The fixed candidate set of (action, rho) the policies choose among (RELEASE aside):
    ORBIT thetas evenly over the turn, GRASP rhos on a grid over the box (on root seed 0 the
    library's learned GRASP edge means as candidates changed nothing: docs/objects.md), LIFT,
    and PLACE psi evenly over [-pi, pi)."""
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
    if "LIFT" in cfg.actions:
        out.append(("LIFT", ()))
    if "PLACE" in cfg.actions:
        n = cfg.place_candidates
        out += [("PLACE", (-math.pi + 2 * math.pi * k / n,)) for k in range(n)]
    return out


def offered(
    cands: Sequence[tuple[str, tuple[float, ...]]], kinds: Sequence[str]
) -> list[tuple[str, tuple[float, ...]]]:
    """The candidates of the action types the world offers now (learn.available_actions),
    RELEASE among them when offered."""
    out = [c for c in cands if c[0] in kinds]
    return out + [("RELEASE", ())] if "RELEASE" in kinds else out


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
        swap_object(self, obj)


def swap_object(robot: WorldDriver, obj: str) -> None:
    """Put object `obj` where the robot's current one is, in the same state, robot and all
    (the driver's perception goes on: it sees the new object at its next look)."""
    state = robot.world.get_state()
    world = World(dataclasses.replace(robot.world.config, object=obj), seed=robot.world.seed)
    world.set_state(state)
    robot.world.close()
    robot.world = world


class _State:
    """use.ring_belief's per-object bearing (or aspect) filters and object weights."""

    def __init__(
        self,
        rl: ring_belief.RingLibrary,
        z: str,
        cfg: BeliefConfig,
        localise: float,
        actions: tuple[str, ...] = ("ORBIT", "GRASP"),
        cands: Sequence[tuple[str, tuple[float, ...]]] = (),
    ):
        self.rl, self.cfg, self.localise = rl, cfg, localise
        self.actions, self.cands = actions, list(cands)  # for the gated lookahead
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
            opens = {a: b for a, b in GATES.items() if b in self.actions}
            if any(cands[i][0] in opens for i in fresh):
                gains = [
                    self.lookahead(cands[i][0], cands[i][1], g) if cands[i][0] in opens else g
                    for i, g in zip(fresh, gains, strict=True)
                ]
                best = first_best(gains)
        every = [0.0] * len(cands)
        for i, g in zip(fresh, gains, strict=True):
            every[i] = g
        return fresh[best], every

    def lookahead(self, action: str, rho: tuple[float, ...], gain: float) -> float:
        """An action that can open another (GRASP a LIFT, LIFT a PLACE) scores the information
        per action of itself and the best candidate it opens, gain + E_z[max gain after z] over
        two actions (an outcome that opens nothing adds none), or its own gain if larger: the
        one-step gain of a GRASP is nothing where only the LIFT after it tells the objects apart."""
        lib, w = self.rl.lib, self.b.weights / self.b.weights.sum()
        pz = sum(
            w[o] * ring_belief.predict(self.rl, f, o, action, rho, self.cfg)[1]
            for o, f in enumerate(self.b.filters)
        )
        after = 0.0
        for zi in np.flatnonzero(pz > LOOKAHEAD_MIN_P):
            z = lib.vocab[zi]
            parts = parse_aspect(z)  # None: the library's UNKNOWN, hands empty
            held, lifted = (parts.held, parts.lifted) if parts else (False, False)
            kinds = available_actions(self.actions, held, lifted)
            if GATES[action] not in kinds:
                continue
            b_z, _ = ring_belief.step(self.rl, self.b, action, rho, z, self.cfg)
            _, g = ring_belief.choose(
                self.rl, b_z, offered(self.cands, kinds), self.cfg, None, self.localise
            )
            after += float(pz[zi]) * max(g)
        return max(gain, (gain + after) / 2.0)

    def update(self, action, rho, z, obj: int) -> tuple[float, np.ndarray]:
        if action in ("ORBIT", "PLACE"):  # the robot stands elsewhere, or the object lies so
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
    run = _Episode(rings, cfg, episode, seed, hidden, keep_frames)
    lib = rings.lib
    run.record(0, "start", None, (), None, None, None, hidden)
    started = time.perf_counter()
    run.identify(hidden)
    identify_actions = run.t
    p = run.state.marginal()
    decision = int(np.argmax(p))
    current = hidden
    if swap_to is not None:
        run.robot.swap(swap_to)
        current = swap_to
    flag_delay = run.monitor(decision, current)
    wall = (time.perf_counter() - started) / max(run.t, 1)
    run.robot.close()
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
    return EpisodeResult(row, run.trace, run.frames)


class _Episode:
    """One episode's robot and filters as it acts, with its trace rows (and camera frames)."""

    def __init__(
        self,
        rings: ring_belief.RingLibrary,
        cfg: IdentifyConfig,
        episode: int,
        seed: int,
        hidden: str,
        keep_frames: bool,
    ) -> None:
        self.lib, self.cfg, self.episode, self.keep_frames = rings.lib, cfg, episode, keep_frames
        box = WorldConfig()
        self.cands = candidates(cfg, box.grasp_low, box.grasp_high)
        self.rng = make_rng(seed, Stream.IDENTIFY)
        self.robot = _Robot(hidden, seed)
        self.state = _State(
            rings, self.robot.aspect, cfg.belief, cfg.localise, cfg.actions, self.cands
        )
        self.trace: list[dict] = []
        self.frames: list[tuple[int, np.ndarray, str, list[float]]] = []
        self.t = 0  # actions so far

    def identify(self, hidden: str) -> None:
        """Act until one object reaches the threshold or the budget is spent, then release."""
        cfg, state = self.cfg, self.state
        while self.t < cfg.budget and state.marginal().max() < cfg.threshold:
            action, rho, gain = self.pick(cfg.policy)
            before, surp, _ = self.act(action, rho, int(np.argmax(state.marginal())))
            self.record(self.t, "identify", action, rho, before, gain, surp, hidden)
        # A held object is released (a lifted one set down as it was picked up, PLACE(0))
        # before the verdict is acted on and before any swap.
        while self.robot.world.grasping or self.robot.world.lifted:
            action, rho = ("PLACE", (0.0,)) if self.robot.world.lifted else ("RELEASE", ())
            before, _, _ = self.act(action, rho, int(np.argmax(state.marginal())))
            self.record(self.t, "identify", action, rho, before, None, None, hidden)

    def monitor(self, decision: int, current: str) -> int | None:
        """`cfg.monitor` actions testing the decision; the action count at the first flag."""
        flag_delay = None
        stat = np.zeros(len(self.lib.objects))
        # The log-likelihood ratio of each object against the decided one since the decision (its
        # own filter's), for the test monitor's posterior weights.
        since = np.zeros(len(self.lib.objects))
        if self.cfg.monitor:
            self.state.start_monitor(decision)
        for m in range(1, self.cfg.monitor + 1):
            action, rho, _ = self.pick("test", decision, since)
            before, surp, log_ev = self.act(action, rho, decision)
            stat = self.state.monitor_stat(cusum_update(stat, log_ev, decision))
            since = since + log_ev - log_ev[decision]
            self.record(
                self.t, "monitor", action, rho, before, None, surp, current, float(stat.max())
            )
            if flag_delay is None and stat.max() > self.cfg.cusum_h:
                flag_delay = m
        return flag_delay

    def act(self, action: str, rho: tuple, obj: int) -> tuple[str, float, np.ndarray]:
        """Act and update the filters (surprise scored for object `obj`): the aspect before, the
        surprise and the objects' log-evidence."""
        before = self.robot.aspect
        self.robot.act(action, rho)
        surp, log_ev = self.state.update(action, rho, self.robot.aspect, obj)
        self.t += 1
        return before, surp, log_ev

    def record(self, t, phase, action, rho, before, gain, surp, true_obj, cusum=None) -> None:
        p = self.state.marginal()
        self.trace.append(
            {
                "episode": self.episode,
                "t": t,
                "phase": phase,
                "action": action,
                "rho": [float(v) for v in rho],
                "aspect_before": before,
                "aspect_after": self.robot.aspect,
                "gain": gain,
                "surprise": surp,
                "cusum": cusum,
                "belief": p.tolist(),
                "true_object": true_obj,
                "map_object": self.lib.objects[int(np.argmax(p))],
            }
        )
        if self.keep_frames and self.robot.rgb is not None:
            self.frames.append((t, self.robot.rgb, self.robot.aspect, p.tolist()))

    def pick(
        self, policy: str, decided: int | None = None, since: np.ndarray | None = None
    ) -> tuple[str, tuple[float, ...], float | None]:
        world = self.robot.world
        kinds = available_actions(self.cfg.actions, world.grasping, world.lifted)
        if kinds == ("RELEASE",):
            return "RELEASE", (), None
        cands = offered(self.cands, kinds)
        if policy == "random":
            types = sorted({a for a, _ in cands})
            kind = types[int(self.rng.integers(len(types)))]
            of_kind = [c for c in cands if c[0] == kind]
            action, rho = of_kind[int(self.rng.integers(len(of_kind)))]
            return action, rho, None
        # Identifying: information about the object (and its bearing); monitoring: the decided
        # object against the others, each in the bearing (or aspect) its own filter believes.
        best, gains = self.state.choose(cands, decided, since)
        return cands[best][0], cands[best][1], float(gains[best])
