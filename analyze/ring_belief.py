"""Belief over (object, bearing phi) with each object's aspect ring (design §6). Pure logic.

analyze.belief keeps a belief over (object, aspect): Markov in the aspect, so every ORBIT from
aspect A is taken to start at a fresh random point of A, consecutive ORBITs count as independent
evidence and where the arcs' boundaries lie is never used. Here each object o keeps its own
filter, and the joint belief is those filters weighted by the objects' evidence:

- an object with a ring (learn.ring) filters its bearing phi on a grid of cells: ORBIT(theta)
  moves the belief by theta - kappa sin(theta) (the ring's warp) with the execution noise
  (learn.ring.orbit_kernel), GRASP and
  RELEASE leave phi where it was (with a small spread: the measured bearing change of a grasp,
  0.01-0.02 rad, and of a release, 0.04-0.06 rad), and the observed aspect z corrects it by
      after ORBIT, RELEASE or a first look:  p(z | phi) = sum_A r_A(phi) L(z | A)
      after GRASP(rho):  p(z | phi) = sum_A r_A(phi) sum_s' p_o(s' | A, GRASP, rho) L(z | s')
  (r the ring's arc membership, p_o the object's learned GRASP edges, L perception's error);
- an object without a ring keeps the aspect filter of analyze.belief (its learned ATG).

The evidence p_o(z | history) of each step multiplies the object's weight; expected information
gain and the swap monitor's CUSUM work on these filters exactly as on analyze.belief's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from analyze.belief import (
    BeliefConfig,
    Library,
    _likelihood,
    entropy,
    first_best,
    floored,
    information,
    initial_belief,
    observed,
    transition,
    view_prior,
)
from learn.ring import (  # hold_kernel: the ring's sequence fit moves the bearing alike
    DEFAULT_CELLS,
    Ring,
    hold_kernel,
    membership,
    orbit_kernel,
)

MONITOR_UNIFORM = 0.5  # the test monitor's uniform share over the other objects (expected_llr)
# How the test monitor values an action's evidence against each other object o (monitor_score):
# "linear" the weighted mean of KL(p_o || p_decided) (expected_llr, the default until session
# 13c); "progress" the expected progress of o's CUSUM towards its alarm, the log-likelihood
# ratio clipped at 0 below and at h above (evidence beyond the alarm is worth nothing);
# "log" the weighted mean of log(1 + KL); "maxmin" the smallest KL over the others (the
# action that best tests the hardest alternative); "posterior" the linear mean with the
# uniform share reweighted by each object's evidence since the decision (the default since
# session 13c); "robust" the expected step when the truth's bearing is less sure than o's
# filter (ROBUST_SPREAD). docs/objects.md, session 13c, measures them.
TEST_UTILITIES = ("linear", "progress", "log", "maxmin", "posterior", "robust")
# rad: "robust"'s spread of the truth's bearing about an alternative's own filter (monitor_score)
ROBUST_SPREAD = math.radians(5.0)


@dataclass(frozen=True)
class RingLibrary:
    """The aspect library plus, per object, its ring (None: that object keeps its ATG filter)."""

    lib: Library
    rings: tuple[Ring | None, ...]
    cells: int = DEFAULT_CELLS
    # rad: spread added to every action's bearing change beyond the measured execution noise,
    # for what the ring does not model (the orbit centre the robot perceives is off the true
    # one for a box that is not the cube it assumes; the heading error moves where a tag is
    # first seen).
    extra: float = 0.0
    cache: dict = field(default_factory=dict, compare=False, hash=False, repr=False)

    def __post_init__(self) -> None:
        if len(self.rings) != len(self.lib.objects):
            raise ValueError("one ring (or None) per library object")

    def arcs(self, o: int) -> tuple[np.ndarray, np.ndarray]:
        """(membership cells x arcs, vocabulary index of each arc)."""
        key = ("arcs", o)
        if key not in self.cache:
            ring = self.rings[o]
            assert ring is not None
            self.cache[key] = (
                membership(ring, self.cells),
                np.array([self.lib.index(a) for a in ring.labels]),
            )
        return self.cache[key]

    def observation(
        self, o: int, action: str | None, rho: Sequence[float], cfg: BeliefConfig
    ) -> np.ndarray:
        """M[j, z] = p(z | phi = cell j) after `action` (None: a plain look)."""
        kind = "GRASP" if action == "GRASP" else "look"
        key = ("obs", o, kind, tuple(float(v) for v in rho) if kind == "GRASP" else (), cfg)
        m = self.cache.get(key)
        if m is None:
            r, idx = self.arcs(o)
            k = len(self.lib.vocab)
            lmat = np.array([_likelihood(self.lib, z, cfg) for z in range(k)])  # [z, s']
            if kind == "GRASP":
                t = transition(self.lib, o, "GRASP", rho, cfg)[idx]  # arcs x s'
                m = r @ (t @ lmat.T)
            else:
                m = r @ lmat.T[idx]
            m.setflags(write=False)
            self.cache[key] = m
        return m

    def row_entropy(
        self, o: int, action: str | None, rho: Sequence[float], cfg: BeliefConfig
    ) -> np.ndarray:
        """H(z | phi = cell j) after `action`: what is left unknown even knowing phi."""
        m = self.observation(o, action, rho, cfg)
        key = ("rowent", id(m))
        h = self.cache.get(key)
        if h is None:
            h = -(m * np.log(np.clip(m, 1e-300, None))).sum(axis=1)
            self.cache[key] = (h, m)  # m kept alive so its id stays unique
            return h
        return h[0]

    def kernel_fft(self, action: str, rho: Sequence[float], o: int) -> np.ndarray:
        """The FFT of object o's bearing kernel for (action, rho): ORBIT with o's warp kappa."""
        ring = self.rings[o]
        kappa = 0.0 if ring is None or action != "ORBIT" else ring.kappa
        key = ("kernel", action, tuple(float(v) for v in rho), kappa)
        k = self.cache.get(key)
        if k is None:
            if action == "ORBIT":
                kern = orbit_kernel(float(rho[0]), self.cells, extra=self.extra, kappa=kappa)
            else:
                kern = hold_kernel(action, self.cells, self.extra)
            k = np.fft.fft(kern)
            self.cache[key] = k
        return k


@dataclass(frozen=True)
class RingBelief:
    """Per object its filter (over cells, or over the vocabulary) and the object marginal."""

    filters: tuple[np.ndarray, ...]
    weights: np.ndarray  # p(o | history), sums to one


def initial(rl: RingLibrary, z: str, cfg: BeliefConfig) -> tuple[RingBelief, np.ndarray]:
    """Uniform over objects and over phi (or the object's views), corrected by the first view;
    also the log evidence of z per object."""
    aspect_b, _ = initial_belief(rl.lib, z, cfg)  # rows: the aspect filters, corrected by z
    prior_rows = _prior_rows(rl.lib, cfg)
    zi = rl.lib.index(z)
    filters, log_ev = [], []
    for o in range(len(rl.lib.objects)):
        if rl.rings[o] is None:
            filters.append(aspect_b[o] / aspect_b[o].sum())
            ev = float((prior_rows[o] * _likelihood(rl.lib, zi, cfg)).sum())
            log_ev.append(math.log(max(ev, 1e-300)))
        else:
            m = rl.observation(o, None, (), cfg)[:, zi]
            f = np.full(rl.cells, 1.0 / rl.cells) * m
            ev = float(f.sum())
            filters.append(floored(f / ev, cfg))
            log_ev.append(math.log(max(ev, 1e-300)))
    lev = np.array(log_ev)
    w = np.exp(lev - lev.max())
    return RingBelief(tuple(filters), floored(w / w.sum(), cfg)), lev


def _prior_rows(lib: Library, cfg: BeliefConfig) -> np.ndarray:
    """analyze.belief.initial_belief's prior before correction, one row per object (sums 1)."""
    b = (1.0 - cfg.floor) * view_prior(lib) + cfg.floor / len(lib.vocab)
    return b / b.sum(axis=1, keepdims=True)


def predict(
    rl: RingLibrary, f: np.ndarray, o: int, action: str, rho: Sequence[float], cfg: BeliefConfig
) -> tuple[np.ndarray, np.ndarray]:
    """(predicted filter, p_o(z | history, action) over the vocabulary) for object o."""
    if rl.rings[o] is None:
        pred = f @ transition(rl.lib, o, action, rho, cfg)
        return pred, observed(pred, cfg)
    pred = np.real(np.fft.ifft(np.fft.fft(f) * rl.kernel_fft(action, rho, o)))
    pred = np.clip(pred, 0.0, None)
    pred /= pred.sum()
    return pred, pred @ rl.observation(o, action, rho, cfg)


def filter_update(
    rl: RingLibrary,
    f: np.ndarray,
    o: int,
    action: str,
    rho: Sequence[float],
    zi: int,
    cfg: BeliefConfig,
) -> tuple[np.ndarray, float]:
    """Object o's filter after (action, rho) and the observed aspect (vocabulary index zi),
    and log p_o(z | that filter's history)."""
    pred, _ = predict(rl, f, o, action, rho, cfg)
    if rl.rings[o] is None:
        post = pred * _likelihood(rl.lib, zi, cfg)
    else:
        post = pred * rl.observation(o, action, rho, cfg)[:, zi]
    ev = float(post.sum())
    post = post / ev if ev > 0 else np.full(post.size, 1.0 / post.size)
    return floored(post, cfg), math.log(max(ev, 1e-300))


def step(
    rl: RingLibrary,
    b: RingBelief,
    action: str,
    rho: Sequence[float],
    z: str,
    cfg: BeliefConfig,
    evidence: bool = True,
) -> tuple[RingBelief, np.ndarray]:
    """The belief after (action, rho) and the observed aspect z; also log p_o(z | history).

    With evidence=False the filters move but the object weights stay: for a GRASP repeated
    from where the robot already tried it (and its RELEASE), whose outcome the first try all
    but fixed, so counting it again would be the same evidence twice."""
    zi = rl.lib.index(z)
    filters, log_ev = [], []
    for o, f in enumerate(b.filters):
        post, lev_o = filter_update(rl, f, o, action, rho, zi, cfg)
        filters.append(post)
        log_ev.append(lev_o)
    lev = np.array(log_ev)
    if not evidence:
        return RingBelief(tuple(filters), b.weights), lev
    logw = np.log(b.weights) + lev
    w = np.exp(logw - logw.max())
    return RingBelief(tuple(filters), floored(w / w.sum(), cfg)), lev


def expected_info_gain(
    rl: RingLibrary,
    b: RingBelief,
    action: str,
    rho: Sequence[float],
    cfg: BeliefConfig,
    weights: np.ndarray | None = None,
    localise: float = 0.0,
) -> float:
    """H(O) - E_z[H(O | z)] in nats after (action, rho), plus `localise` times the expected
    information about each object's bearing, I(z; phi | O) (so that the robot also finds where
    it stands, which a myopic gain about the object alone does not value: it is what makes the
    next ORBIT's outcome telling). `weights` replaces the object marginal (the monitor's
    half-on-the-decided-object weighting)."""
    w = b.weights if weights is None else weights
    w = w / w.sum()
    zd = []
    about_phi = 0.0
    for o, f in enumerate(b.filters):
        pred, zdist = predict(rl, f, o, action, rho, cfg)
        zd.append(zdist)
        if localise and rl.rings[o] is not None:
            about_phi += w[o] * (entropy(zdist) - float(pred @ rl.row_entropy(o, action, rho, cfg)))
    joint = w[:, None] * np.array(zd)
    return information(joint, entropy(w)) + localise * max(0.0, about_phi)


def choose(
    rl: RingLibrary,
    b: RingBelief,
    candidates: Sequence[tuple[str, tuple[float, ...]]],
    cfg: BeliefConfig,
    weights: np.ndarray | None = None,
    localise: float = 0.0,
) -> tuple[int, list[float]]:
    """The candidate with the largest expected information gain (the first of ties), and all."""
    gains = [expected_info_gain(rl, b, a, rho, cfg, weights, localise) for a, rho in candidates]
    return first_best(gains), gains


def expected_llr(
    rl: RingLibrary,
    b: RingBelief,
    action: str,
    rho: Sequence[float],
    cfg: BeliefConfig,
    decided: int,
    uniform: float = MONITOR_UNIFORM,
    alternatives: Sequence[np.ndarray | None] | None = None,
) -> float:
    """The swap monitor's expected CUSUM step if the object were now another one: the mean over
    the other objects o of KL(p_o(z) || p_decided(z)) after (action, rho) (nats), each
    predicted from its own filter or, where `alternatives[o]` is given, from that one (the
    monitor's post-change filter, analyze.swap_filter), weighted half by the others' current
    weights (renormalised: the look-alikes the history has not ruled out) and half uniformly
    (a swap may bring any of them, also one ruled out before the decision); `uniform` sets the
    uniform share (0.5 chosen on root seed 0 between 0, which missed swaps to ruled-out
    objects, and 1, which missed those within the look-alike triple: docs/objects.md). The
    CUSUM of o grows by log p_o(z) - log p_decided(z) per step, whose expectation when o is
    in front of the robot is that KL, and whose expectation when the decided object still is,
    -KL(p_decided || p_o), pulls the statistic back down."""
    zd = _predicted_views(rl, b, action, rho, cfg, alternatives, decided)
    others = [o for o in range(len(zd)) if o != decided]
    if not others:
        return 0.0
    q = zd[decided]
    kl = np.array([float(zd[o] @ (np.log(zd[o]) - np.log(q))) for o in others])
    return float(_others_weights(b, others, uniform) @ kl)


def _others_weights(
    b: RingBelief, others: Sequence[int], uniform: float, share: np.ndarray | float = 1.0
) -> np.ndarray:
    """The test monitor's weights of the other objects: (1 - uniform) times their current
    weights (renormalised) plus the uniform share, each object's part of it scaled by `share`
    ("posterior": its likelihood ratio since the decision)."""
    post = b.weights[others] / b.weights[others].sum()
    return (1.0 - uniform) * post + uniform * share / len(others)


def _filter_of(
    b: RingBelief, o: int, alternatives: Sequence[np.ndarray | None] | None, decided: int
) -> np.ndarray:
    """Object o's bearing filter for a prediction: its own, or `alternatives[o]` where given
    (the monitor's post-change filter; never for the decided object)."""
    alt = None if alternatives is None or o == decided else alternatives[o]
    return b.filters[o] if alt is None else alt


def _predicted_views(
    rl: RingLibrary,
    b: RingBelief,
    action: str,
    rho: Sequence[float],
    cfg: BeliefConfig,
    alternatives: Sequence[np.ndarray | None] | None,
    decided: int,
) -> list[np.ndarray]:
    """p_o(z) after (action, rho) per object (clipped > 0): each from its own filter or, where
    `alternatives[o]` is given (never for the decided object), from that one."""
    zd = []
    for o in range(len(b.filters)):
        _, zdist = predict(rl, _filter_of(b, o, alternatives, decided), o, action, rho, cfg)
        zd.append(np.clip(zdist / zdist.sum(), 1e-300, None))
    return zd


def monitor_score(
    rl: RingLibrary,
    b: RingBelief,
    action: str,
    rho: Sequence[float],
    cfg: BeliefConfig,
    decided: int,
    utility: str = "linear",
    stat: np.ndarray | None = None,
    h: float = 4.0,
    uniform: float = MONITOR_UNIFORM,
    alternatives: Sequence[np.ndarray | None] | None = None,
    since: np.ndarray | None = None,
) -> float:
    """How well (action, rho) tests the decided object against the others, by `utility`
    (TEST_UTILITIES). "linear" is expected_llr. The others keep its weights w_o (half their
    current weights, half uniform) except in "maxmin", which weighs none (a swap may bring
    any), and in "posterior".

    Why not linear: a tag look-alike whose views come in another order has a KL of several nats
    at nearly every action, a near twin (the same views, other arc widths) a fraction of a nat
    at a few; the sum is then ruled by the look-alike's variation, though nearly any action
    catches it, and the twin is left untested. "progress" scores, per o, what the CUSUM needs:
    E_{z ~ p_o}[min(h, max(0, S_o + LLR_o(z)))] - min(S_o, h), with LLR_o(z) = log p_o(z) -
    log p_decided(z) and S_o the CUSUM now (`stat`, zeros if None): an alternative whose ratio
    passes the distance still to go at every view is saturated, so the actions are told apart
    by what they do for the others (S_o >= h: the alarm is raised, o adds nothing).

    "posterior" keeps the linear KL but weighs o by (1 - u) p(o | history) + u e^{L_o} / n,
    L_o = `since`, the log-likelihood ratio of o against the decided object since the decision
    (zeros if None: then it equals "linear"). The uniform share u / n is the prior of "a swap
    at the decision brought o"; e^{L_o} is that hypothesis's likelihood ratio, so the share is
    the posterior of "o was swapped in" and the mix the posterior of which object is in front.
    A look-alike that one monitor action has ruled out (L ~ -6 nats) stops ruling the sum,
    while "linear" keeps u / n on it whatever the evidence; a suspect whose ratio grows is
    tested harder. It takes the change at the decision, where the swap experiment puts it: a
    monitor that ran long would want a prior over change times.

    "robust" scores E_{z ~ p~_o}[LLR_o(z)] = KL(p~_o || p_d) - KL(p~_o || p_o), the expected
    CUSUM step if the truth were o with its bearing ROBUST_SPREAD less sure than o's filter
    says (p~_o: o's filter blurred by that much): aiming at a boundary o's filter places
    wrongly by a few degrees costs instead of paying."""
    if utility == "linear":
        return expected_llr(rl, b, action, rho, cfg, decided, uniform, alternatives)
    if utility not in TEST_UTILITIES:
        raise ValueError(f"test utility must be one of {', '.join(TEST_UTILITIES)}")
    zd = _predicted_views(rl, b, action, rho, cfg, alternatives, decided)
    others = [o for o in range(len(zd)) if o != decided]
    if not others:
        return 0.0
    logq = np.log(zd[decided])
    llr = [np.log(zd[o]) - logq for o in others]
    kl = np.array([float(zd[o] @ r) for o, r in zip(others, llr, strict=True)])
    if utility == "maxmin":
        return float(kl.min())
    if utility == "robust":
        gain = []
        for o, r in zip(others, llr, strict=True):
            if rl.rings[o] is None:
                gain.append(float(zd[o] @ r))
                continue
            key = ("blur", ROBUST_SPREAD)
            kf = rl.cache.get(key)
            if kf is None:
                kf = rl.cache[key] = np.fft.fft(orbit_kernel(0.0, rl.cells, extra=ROBUST_SPREAD))
            f = _filter_of(b, o, alternatives, decided)
            wide = np.clip(np.real(np.fft.ifft(np.fft.fft(f) * kf)), 0.0, None)
            _, pz = predict(rl, wide / wide.sum(), o, action, rho, cfg)
            gain.append(float((pz / pz.sum()) @ r))
        return float(_others_weights(b, others, uniform) @ np.array(gain))
    if utility == "posterior":
        lr = np.zeros(len(zd)) if since is None else np.asarray(since, float)
        share = np.exp(np.clip(lr[others], -50.0, 50.0))
        return float(_others_weights(b, others, uniform, share) @ kl)
    w = _others_weights(b, others, uniform)
    if utility == "log":
        return float(w @ np.log1p(np.maximum(kl, 0.0)))
    s = np.zeros(len(zd)) if stat is None else np.asarray(stat, float)
    gain = []
    for o, r in zip(others, llr, strict=True):
        now = float(s[o])  # past h the alarm is raised: nothing more to gain
        gain.append(float(zd[o] @ (np.clip(now + r, 0.0, h) - now)) if now < h else 0.0)
    return float(w @ np.array(gain))


def choose_test(
    rl: RingLibrary,
    b: RingBelief,
    candidates: Sequence[tuple[str, tuple[float, ...]]],
    cfg: BeliefConfig,
    decided: int,
    uniform: float = MONITOR_UNIFORM,
    alternatives: Sequence[np.ndarray | None] | None = None,
    utility: str = "linear",
    stat: np.ndarray | None = None,
    h: float = 4.0,
    since: np.ndarray | None = None,
) -> tuple[int, list[float]]:
    """The candidate that best tests the decided object against the others (monitor_score; the
    first of ties), and all scores."""
    scores = [
        monitor_score(rl, b, a, rho, cfg, decided, utility, stat, h, uniform, alternatives, since)
        for a, rho in candidates
    ]
    return first_best(scores), scores
