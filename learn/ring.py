"""An object's aspect ring: where its visual aspects lie on the circle of bearings (design §6).

The ring is fitted from a model's ORBIT experiences <A, theta, B> alone (no ground truth, no
poses): the arcs' order by angular synchronisation of the aspects' centres, their widths and a
boundary softness by maximum likelihood under the simulator's execution noise
(collect.config.NoiseConfig), first per ORBIT and then over the runs' whole action sequences
(fit_ring_sequence). The model is docs/objects.md, *The model library*. Pure numpy and scipy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.special import ndtr

DEFAULT_CELLS = 360  # 1 deg: the triple's boundaries differ by a few degrees
SLIP_MIN = 0.01  # rad, ORBIT execution noise floor (NoiseConfig.orbit_slip_min)
SLIP_PER_RAD = 0.02  # rad per rad travelled (NoiseConfig.orbit_slip_per_rad)
FIT_EPS = 0.02  # share of outcomes the ring does not explain (perception errors, pushes)
MIN_SHARE = 0.02  # an aspect starting fewer of the ORBITs than this is not an arc of the ring
MIN_SOFTNESS = math.radians(0.5)


class RingError(ValueError):
    """No ring can be fitted (too few aspects or experiences)."""


@dataclass(frozen=True)
class Ring:
    """Arcs in order of increasing bearing: arc i is [starts[i], starts[i + 1]) (cyclic)."""

    labels: tuple[str, ...]
    starts: tuple[float, ...]  # rad, starts[0] == 0, increasing, < 2 pi
    softness: float  # rad: the std of a boundary's position (perception flicker near it)
    experiences: int = 0  # ORBIT experiences the fit used
    loglik: float = 0.0  # their mean log-likelihood under the fitted ring (nats)

    def __post_init__(self) -> None:
        if len(self.labels) < 2 or len(self.labels) != len(self.starts):
            raise RingError("a ring needs >= 2 arcs and one start per label")
        if len(set(self.labels)) != len(self.labels):
            raise RingError("a ring's labels must be distinct")
        s = np.asarray(self.starts)
        if abs(s[0]) > 1e-9 or np.any(np.diff(s) <= 0) or s[-1] >= 2 * math.pi:
            raise RingError("ring starts must begin at 0, increase and stay below 2 pi")
        if not self.softness > 0:
            raise RingError("ring softness must be > 0")

    @property
    def widths(self) -> np.ndarray:
        s = np.asarray(self.starts)
        return np.diff(np.append(s, 2 * math.pi))

    def to_dict(self) -> dict:
        return {
            "labels": list(self.labels),
            "starts": list(self.starts),
            "softness": self.softness,
            "experiences": self.experiences,
            "loglik": self.loglik,
        }

    @classmethod
    def from_dict(cls, d: dict) -> Ring:
        # A ring with an orbit warp (ORBIT(theta) turning theta - kappa sin theta) would be
        # filtered without it: refused rather than read as another ring.
        if float(d.get("kappa", 0.0)) != 0.0:
            raise RingError(f"a ring with an orbit warp (kappa {d['kappa']}): rebuild the library")
        return cls(
            tuple(str(v) for v in d["labels"]),
            tuple(float(v) for v in d["starts"]),
            float(d["softness"]),
            int(d.get("experiences", 0)),
            float(d.get("loglik", 0.0)),
        )


def grid(cells: int = DEFAULT_CELLS) -> np.ndarray:
    """Cell centres in [0, 2 pi)."""
    return (np.arange(cells) + 0.5) * (2 * math.pi / cells)


def _membership(starts: np.ndarray, softness: float, phi: np.ndarray) -> np.ndarray:
    """r[j, i]: the share of cell j that arc i holds (rows sum to one)."""
    widths = np.diff(np.append(starts, 2 * math.pi))
    centres = starts + widths / 2
    x = np.mod(phi[:, None] - centres[None, :] + math.pi, 2 * math.pi) - math.pi
    r = ndtr((x + widths / 2) / softness) - ndtr((x - widths / 2) / softness)
    r = np.clip(r, 0.0, None) + 1e-12
    return r / r.sum(axis=1, keepdims=True)


def membership(ring: Ring, cells: int = DEFAULT_CELLS) -> np.ndarray:
    """p(aspect = labels[i] | phi = cell j), rows summing to one."""
    return _membership(np.asarray(ring.starts), ring.softness, grid(cells))


def slip(theta: float | np.ndarray) -> np.ndarray:
    """The std of the executed turn for a commanded theta (rad)."""
    return np.maximum(SLIP_MIN, SLIP_PER_RAD * np.abs(theta))


def orbit_kernel(theta: float, cells: int = DEFAULT_CELLS, extra: float = 0.0) -> np.ndarray:
    """k[d]: probability that ORBIT(theta) moves phi by d cells (circular, sums to one), the
    executed turn theta + N(0, slip(theta)^2 + extra^2)."""
    return _kernels(np.array([theta]), cells, extra)[0]


def _kernels(thetas: np.ndarray, cells: int, extra: float = 0.0) -> np.ndarray:
    """orbit_kernel for many thetas at once (rows), vectorised."""
    step = 2 * math.pi / cells
    d = np.arange(cells) * step
    sd = np.hypot(slip(thetas), extra)[:, None]
    x = np.mod(d[None, :] - thetas[:, None] + math.pi, 2 * math.pi) - math.pi
    # Cell-integrated Gaussian: a turn smaller than a cell still moves mass in proportion.
    k = ndtr((x + step / 2) / sd) - ndtr((x - step / 2) / sd)
    return k / k.sum(axis=1, keepdims=True)


def shift(f: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """(k * f)[j] = sum_d f[j - d] k[d]: a belief over phi moved by the kernel (circular)."""
    return np.real(np.fft.ifft(np.fft.fft(f) * np.fft.fft(kernel)))


def order(labels: Sequence[str], data: Sequence[tuple[int, float, int]]) -> np.ndarray:
    """Estimated arc centres (rad) by angular synchronisation of c_B - c_A ~ theta."""
    k = len(labels)
    h = np.zeros((k, k), complex)
    for a, theta, b in data:
        if a != b:
            h[b, a] += np.exp(1j * theta)
            h[a, b] += np.exp(-1j * theta)
    _, vecs = np.linalg.eigh(h)
    return np.mod(np.angle(vecs[:, -1]), 2 * math.pi)


def _loglik(starts, softness, a, b, kern, phi, eps) -> np.ndarray:
    r = _membership(starts, softness, phi)  # cells x K
    f = np.fft.fft(r, axis=0)
    # c[lag, A, B] = sum_j r_A(j) r_B(j + lag): start in A, land lag cells on, in B.
    c = np.real(np.fft.ifft(np.conj(f)[:, :, None] * f[:, None, :], axis=0))
    size = r.sum(axis=0)
    p = np.einsum("nl,nl->n", kern, c[:, a, b].T) / size[a]
    k = r.shape[1]
    return np.log((1 - eps) * np.clip(p, 0.0, 1.0) + eps / (k + 1))


def fit_ring(
    experiences: Sequence[tuple[str, float, str]],
    cells: int = DEFAULT_CELLS,
    eps: float = FIT_EPS,
    min_share: float = MIN_SHARE,
) -> Ring:
    """The maximum-likelihood ring of ORBIT experiences (aspect_before, theta, aspect_after).

    Only visual aspects that start at least `min_share` of the ORBITs are arcs; experiences from
    or to any other aspect are left out of the fit."""
    starts_count: dict[str, int] = {}
    for s, _, _ in experiences:
        starts_count[s] = starts_count.get(s, 0) + 1
    total = sum(starts_count.values())
    labels = sorted(a for a, n in starts_count.items() if n >= min_share * total and a)
    if len(labels) < 2:
        raise RingError(f"a ring needs >= 2 aspects with >= {min_share:.0%} of the ORBITs")
    index = {a: i for i, a in enumerate(labels)}
    data = [
        (index[s], float(t), index[s2]) for s, t, s2 in experiences if s in index and s2 in index
    ]
    if len(data) < 2 * len(labels):
        raise RingError(f"too few ORBIT experiences between ring aspects ({len(data)})")
    centres = order(labels, data)
    perm = np.argsort(centres, kind="stable")
    labels = [labels[i] for i in perm]
    centres = centres[perm]
    remap = {int(old): new for new, old in enumerate(perm)}
    a = np.array([remap[d[0]] for d in data])
    b = np.array([remap[d[2]] for d in data])
    thetas = np.array([d[1] for d in data])
    # Initial boundaries halfway between consecutive centres, rotated so the first is at 0.
    nxt = np.roll(centres, -1)
    gaps = np.mod(nxt - centres, 2 * math.pi)
    bounds = np.mod(centres + gaps / 2, 2 * math.pi)  # end of arc i = start of arc i + 1
    start = np.roll(bounds, 1)
    widths0 = np.mod(np.roll(start, -1) - start, 2 * math.pi)
    widths0 = np.where(widths0 <= 0, 2 * math.pi / len(labels), widths0)
    widths0 = widths0 / widths0.sum() * 2 * math.pi
    phi = grid(cells)
    nk = len(labels) - 1  # free log-widths
    kern = _kernels(thetas, cells)

    def objective(x: np.ndarray) -> float:
        st, soft = _unpack_arcs(x, nk)
        return -float(_loglik(st, soft, a, b, kern, phi, eps).sum())

    x0 = _pack_arcs(widths0, math.radians(2.0))
    limits: list[tuple[float | None, float | None]] = [(None, None)] * len(x0)
    res = minimize(objective, x0, method="L-BFGS-B", bounds=limits)
    st, soft = _unpack_arcs(res.x, nk)
    return Ring(
        tuple(labels),
        tuple(float(v) for v in st),
        float(soft),
        len(data),
        -float(res.fun) / len(data),
    )


def _pack_arcs(widths: np.ndarray, softness_above_floor: float) -> np.ndarray:
    """The optimiser's vector: K - 1 log-widths relative to the first, then the log softness
    above MIN_SOFTNESS (widths are renormalised to 2 pi, so the first is not free)."""
    logw = np.log(widths)
    return np.concatenate([logw[1:] - logw[0], [math.log(softness_above_floor)]])


def _unpack_arcs(x: np.ndarray, nk: int) -> tuple[np.ndarray, float]:
    """(arc starts from 0, softness) from _pack_arcs' vector, nk = K - 1."""
    z = np.concatenate([[0.0], x[:nk]])
    w = np.exp(z - z.max())
    w = w / w.sum() * 2 * math.pi
    return np.concatenate([[0.0], np.cumsum(w)[:-1]]), MIN_SOFTNESS + math.exp(x[nk])


def ring_loglik(
    ring: Ring,
    experiences: Sequence[tuple[str, float, str]],
    cells: int = DEFAULT_CELLS,
    eps: float = FIT_EPS,
) -> float:
    """Mean log-likelihood of ORBIT experiences between the ring's aspects (others left out)."""
    index = {a: i for i, a in enumerate(ring.labels)}
    data = [(index[s], t, index[s2]) for s, t, s2 in experiences if s in index and s2 in index]
    if not data:
        raise RingError("no experience between the ring's aspects")
    a = np.array([d[0] for d in data])
    b = np.array([d[2] for d in data])
    kern = _kernels(np.array([d[1] for d in data]), cells)
    ll = _loglik(np.asarray(ring.starts), ring.softness, a, b, kern, grid(cells), eps)
    return float(ll.mean())


# ------------------------------------------------------------------------ the sequence fit
GRASP_SPREAD = 0.02  # rad: bearing change of a GRASP (measured: std 0.007-0.024 rad per run)
RELEASE_SPREAD = 0.05  # rad: of a RELEASE (std 0.04-0.06 rad)
SEQ_RESET = 1e-3  # per-step share of the filter reset to uniform: a push the kernels miss

# One run as the learner lived it: its first aspect, then per action (action, theta for an
# ORBIT else 0, the aspect seen after it).
Sequence_ = tuple[str, Sequence[tuple[str, float, str]]]


def _step_kernels(steps: Sequence[tuple[str, float, str]], cells: int) -> np.ndarray:
    """rfft of each action's bearing kernel: ORBIT's execution noise, GRASP/RELEASE a spread."""
    kern = np.empty((len(steps), cells))
    orbit = np.array([i for i, s in enumerate(steps) if s[0] == "ORBIT"], int)
    if orbit.size:
        kern[orbit] = _kernels(np.array([steps[i][1] for i in orbit]), cells)
    for i, (action, _, _) in enumerate(steps):
        if action != "ORBIT":
            kern[i] = hold_kernel(action, cells)
    return np.fft.rfft(kern, axis=1)


def hold_kernel(action: str, cells: int = DEFAULT_CELLS) -> np.ndarray:
    """The bearing kernel of a GRASP or a RELEASE (the base stays, up to its measured spread)."""
    spread = GRASP_SPREAD if action == "GRASP" else RELEASE_SPREAD
    return orbit_kernel(0.0, cells, extra=spread)


def _prepare(seqs: Sequence[Sequence_], labels: Sequence[str], cells: int):
    index = {a: i for i, a in enumerate(labels)}
    out = []
    for first, steps in seqs:
        obs = np.array([index.get(first, -1), *(index.get(s[2], -1) for s in steps)], int)
        out.append((obs, _step_kernels(steps, cells)))
    return out


def _sequence_loglik(starts, softness, prepared, cells: int, eps: float) -> float:
    r = _membership(starts, softness, grid(cells))
    k = r.shape[1]
    lik = (1 - eps) * r + eps / (k + 1)  # p(z | phi) for a ring aspect z, with the floor
    total = 0.0
    for obs, kf in prepared:
        f = np.full(cells, 1.0 / cells)
        for t in range(len(obs)):
            if t:  # the action before observation t moves the bearing
                f = np.fft.irfft(np.fft.rfft(f) * kf[t - 1], n=cells)
                f = (1 - SEQ_RESET) * np.clip(f, 0.0, None) + SEQ_RESET / cells
            z = obs[t]
            if z < 0:  # not a ring arc (a grasp aspect, a rare view): uninformative
                continue
            f = f * lik[:, z]
            s = float(f.sum())
            total += math.log(s)
            f /= s
    return total


def sequence_loglik(
    ring: Ring, seqs: Sequence[Sequence_], cells: int = DEFAULT_CELLS, eps: float = FIT_EPS
) -> float:
    """Log-likelihood of whole runs' aspect sequences under the ring (a forward filter over
    the bearing along each run; sum of the log normalisers)."""
    prepared = _prepare(seqs, ring.labels, cells)
    return _sequence_loglik(np.asarray(ring.starts), ring.softness, prepared, cells, eps)


def fit_ring_sequence(
    seqs: Sequence[Sequence_],
    init: Ring,
    cells: int = DEFAULT_CELLS,
    eps: float = FIT_EPS,
    maxiter: int = 60,
) -> Ring:
    """The ring maximising the likelihood of the runs' whole action sequences, from `init`
    (the experience fit: its labels and order stay).

    fit_ring takes every ORBIT to start uniformly inside the arc it was seen from; in a
    learning run it does not (after a small crossing ORBIT the robot stands near a boundary,
    and the learner's thetas are placed), and a placed start biases the widths. Here the
    bearing is tracked along each run instead: phi moves by each ORBIT's executed turn (its
    execution noise), by a small spread for GRASP / RELEASE, and each ring aspect seen
    corrects it through the soft arcs with the floor eps (other aspects say nothing). Only the
    experiences log: the aspects and the commanded rho."""
    labels = list(init.labels)
    nk = len(labels) - 1
    prepared = _prepare(seqs, labels, cells)
    n_obs = sum(int((obs >= 0).sum()) for obs, _ in prepared)
    if n_obs < 2 * len(labels):
        raise RingError(f"too few ring aspects in the sequences ({n_obs})")
    # The first arc's start stays the origin: the likelihood only sees relative bearings, but
    # a rotation is not free here as in fit_ring: phi starts uniform, so the origin is any.

    def objective(x: np.ndarray) -> float:
        st, soft = _unpack_arcs(x, nk)
        return -_sequence_loglik(st, soft, prepared, cells, eps)

    soft0 = max(init.softness - MIN_SOFTNESS, math.radians(0.2))
    x0 = _pack_arcs(init.widths, soft0)
    res = minimize(objective, x0, method="L-BFGS-B", options={"maxiter": maxiter})
    st, soft = _unpack_arcs(res.x, nk)
    return Ring(
        tuple(labels),
        tuple(float(v) for v in st),
        float(soft),
        init.experiences,
        -float(res.fun) / n_obs,
    )


def smooth_bearings(
    ring: Ring, seq: Sequence_, cells: int = DEFAULT_CELLS, eps: float = FIT_EPS
) -> list[tuple[float, float]]:
    """The bearing before each action of one run given the whole run (forward-backward under
    fit_ring_sequence's model): per action, the circular mean and the circular std (rad) of the
    smoothed posterior. What a GRASP's outcome is tied to where the robot stood."""
    ((obs, kf),) = _prepare([seq], ring.labels, cells)
    r = _membership(np.asarray(ring.starts), ring.softness, grid(cells))
    lik = (1 - eps) * r + eps / (r.shape[1] + 1)
    ones = np.ones(cells)

    def evidence(t: int) -> np.ndarray:
        return ones if obs[t] < 0 else lik[:, obs[t]]

    fwd = np.empty((len(obs), cells))
    f = np.full(cells, 1.0 / cells)
    for t in range(len(obs)):
        if t:
            f = np.fft.irfft(np.fft.rfft(f) * kf[t - 1], n=cells)
            f = (1 - SEQ_RESET) * np.clip(f, 0.0, None) + SEQ_RESET / cells
        f = f * evidence(t)
        f /= f.sum()
        fwd[t] = f
    b = np.ones(cells)
    out = [(0.0, 0.0)] * (len(obs) - 1)
    for t in range(len(obs) - 1, 0, -1):
        # The transpose of the step: the kernel's correlation, and the reset's uniform share.
        m = b * evidence(t)
        b = np.fft.irfft(np.fft.rfft(m) * np.conj(kf[t - 1]), n=cells)
        b = (1 - SEQ_RESET) * np.clip(b, 0.0, None) + SEQ_RESET * m.mean()
        b /= b.max()
        post = fwd[t - 1] * b
        z = complex(np.exp(1j * grid(cells)) @ (post / post.sum()))
        spread = math.sqrt(-2.0 * math.log(min(max(abs(z), 1e-12), 1.0)))
        out[t - 1] = (float(np.mod(np.angle(z), 2 * math.pi)), spread)
    return out
