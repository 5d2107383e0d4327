"""The learned ATGs as forward models over aspects (design §6). Pure logic.

The library's shared aspect vocabulary (plus UNKNOWN), each object's transition matrices
p_o(s' | s, a, rho), perception's error L(z | s') and the aspect filter of an object without a
ring, b'(o, s') = sum_s b(o, s) p_o(s' | s, a, rho) corrected by L; also the information-gain
arithmetic and the swap monitor's CUSUM.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from learn.forward import DEFAULT_FLOOR, DEFAULT_MIN_STD, ModelEdge, pooled_prior, predict

UNKNOWN = "?"  # any aspect outside the library's vocabulary
# The prior width of an action type none of whose edges was seen 3 times (hand-made libraries):
# a quarter turn's sixth for ORBIT (about a region's spread) and PLACE, a third of the GRASP box
# per axis.
FALLBACK_PRIOR = {"ORBIT": (0.25,), "GRASP": (0.07, 0.03, 0.09), "PLACE": (0.25,)}


@dataclass(frozen=True)
class BeliefConfig:
    floor: float = DEFAULT_FLOOR  # forward-model share for unseen outcomes (learn.forward)
    obs_error: float = 0.02  # eta: perception reports another aspect than the true one
    # Mixed into every posterior: no (object, aspect) ever reaches exactly zero by underflow, so
    # a belief can always recover (after a swap, say) and logs never meet log(0).
    belief_floor: float = 1e-9
    orbit_min_std: float = DEFAULT_MIN_STD["ORBIT"]  # rad, added to every ORBIT edge width
    grasp_min_std: float = DEFAULT_MIN_STD["GRASP"]  # m, added to every GRASP edge width

    def __post_init__(self) -> None:
        if not 0.0 < self.floor <= 1.0:
            raise ValueError(f"floor must be in (0, 1], got {self.floor!r}")
        if not 0.0 < self.obs_error < 1.0:
            raise ValueError(f"obs_error must be in (0, 1), got {self.obs_error!r}")
        if not 0.0 <= self.belief_floor < 1e-3:
            raise ValueError(f"belief_floor must be in [0, 1e-3), got {self.belief_floor!r}")
        if self.orbit_min_std < 0 or self.grasp_min_std < 0:
            raise ValueError("minimum edge widths must be >= 0")

    @property
    def min_std(self) -> dict[str, float]:
        return {"ORBIT": self.orbit_min_std, "GRASP": self.grasp_min_std}


@dataclass(frozen=True)
class Library:
    """What the belief needs of each model: its aspects and its edges, grouped for lookup."""

    objects: tuple[str, ...]
    vocab: tuple[str, ...]  # every model's aspects, sorted, then UNKNOWN
    aspects: tuple[frozenset[str], ...]  # per object
    out: tuple[Mapping[tuple[str, str], tuple[ModelEdge, ...]], ...]  # per object: (s, a) -> edges
    # Per action type, the std of the covariance prior of the student predictive: the median
    # width of the library's edges seen >= 3 times (FALLBACK_PRIOR when there are none).
    prior: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    # Transition matrices already computed, per (object, action, rho, config): the candidate
    # set is fixed, so an episode asks for the same few hundred over and over.
    cache: dict = field(default_factory=dict, compare=False, hash=False, repr=False)

    @classmethod
    def build(cls, models: Mapping[str, tuple[Sequence[str], Sequence[ModelEdge]]]) -> Library:
        """From {object: (aspects, edges)} (e.g. learn.library.ObjectModel's)."""
        if not models:
            raise ValueError("a library needs at least one object")
        objects = tuple(models)
        vocab = sorted({a for aspects, _ in models.values() for a in aspects})
        outs = []
        for _, edges in models.values():
            table: dict[tuple[str, str], list[ModelEdge]] = {}
            for e in edges:
                table.setdefault((e.aspect_from, e.action), []).append(e)
            outs.append({k: tuple(v) for k, v in table.items()})
        every = [e for _, edges in models.values() for e in edges]
        prior = {}
        for action, fallback in FALLBACK_PRIOR.items():
            try:
                prior[action] = pooled_prior(every, action)
            except ValueError:
                prior[action] = fallback
        return cls(
            objects,
            (*vocab, UNKNOWN),
            tuple(frozenset(models[o][0]) for o in objects),
            tuple(outs),
            prior,
        )

    def index(self, aspect: str) -> int:
        """The vocabulary slot of an observed aspect (UNKNOWN's for one no model has seen)."""
        try:
            return self.vocab.index(aspect)
        except ValueError:
            return len(self.vocab) - 1


def _likelihood(lib: Library, z: int, cfg: BeliefConfig) -> np.ndarray:
    """L(z | s') over the vocabulary."""
    k = len(lib.vocab)
    out = np.full(k, cfg.obs_error / k)
    out[z] += 1.0 - cfg.obs_error
    return out


def view_prior(lib: Library) -> np.ndarray:
    """One row per object, uniform over its non-grasp aspects (each row sums to one)."""
    b = np.zeros((len(lib.objects), len(lib.vocab)))
    for i, aspects in enumerate(lib.aspects):
        views = [lib.vocab.index(a) for a in aspects if "grasp" not in a]
        if views:
            b[i, views] = 1.0 / len(views)
        else:
            b[i, :] = 1.0 / len(lib.vocab)
    return b


def initial_belief(lib: Library, z: str, cfg: BeliefConfig) -> tuple[np.ndarray, float]:
    """Uniform over objects, uniform over each object's non-grasp aspects, corrected by z."""
    b = view_prior(lib) / len(lib.objects)
    # Every object keeps a floor share of prior mass on every view, so a first view no model
    # has seen (UNKNOWN) never zeroes the whole belief.
    b = (1.0 - cfg.floor) * b + cfg.floor / b.size
    return correct(b, lib, z, cfg)


def outcomes(
    lib: Library, obj: int, aspect: str, action: str, rho: Sequence[float], cfg: BeliefConfig
) -> np.ndarray:
    """p_obj(s' | aspect, action, rho) over the vocabulary. Each edge's density is its
    posterior predictive (learn.forward "student"): on root seed 0 it identified 0.60 against
    the fitted Gaussian's 0.52 and scored held-out transitions better (docs/objects.md)."""
    return predict(
        lib.out[obj].get((aspect, action), ()),
        rho,
        lib.vocab,
        cfg.floor,
        cfg.min_std,
        "student",
        lib.prior,
    )


def transition(
    lib: Library, obj: int, action: str, rho: Sequence[float], cfg: BeliefConfig
) -> np.ndarray:
    """T[s, s'] = p_obj(s' | s, action, rho) over the vocabulary, computed once per
    (object, action, rho, config) and kept in the library's cache (read-only)."""
    key = (obj, action, tuple(float(v) for v in rho), cfg)
    t = lib.cache.get(key)
    if t is None:
        t = np.array([outcomes(lib, obj, s, action, rho, cfg) for s in lib.vocab])
        t.setflags(write=False)
        lib.cache[key] = t
    return t


def correct(b: np.ndarray, lib: Library, z: str, cfg: BeliefConfig) -> tuple[np.ndarray, float]:
    """The posterior after observing aspect z, and the evidence p(z) under the prior b."""
    joint = b * _likelihood(lib, lib.index(z), cfg)[None, :]
    evidence = float(joint.sum())
    if not evidence > 0.0:  # cannot happen with the floors; guard the invariant anyway
        raise ValueError("belief lost all mass")
    return floored(joint / evidence, cfg), evidence


def floored(p: np.ndarray, cfg: BeliefConfig) -> np.ndarray:
    """p mixed with a belief_floor share of uniform: nothing underflows to exactly zero, so a
    belief can always recover."""
    return (1.0 - cfg.belief_floor) * p + cfg.belief_floor / p.size


def entropy(p: np.ndarray) -> float:
    p = p[p > 0]
    return float(-(p * np.log(p)).sum())


def observed(pred: np.ndarray, cfg: BeliefConfig) -> np.ndarray:
    """The distribution of the reported aspect z from one of the true aspect s' (per row):
    sum_s' pred[s'] L[z, s'] with L[z, s'] = (1 - eta) [z = s'] + eta / K."""
    k = pred.shape[-1]
    return (1.0 - cfg.obs_error) * pred + (cfg.obs_error / k) * pred.sum(axis=-1, keepdims=True)


def information(joint: np.ndarray, h_prior: float) -> float:
    """H(O) - E_z[H(O | z)] in nats from joint[o, z] = p(o, z) and H(O) (at least 0)."""
    pz = joint.sum(axis=0)
    h_post = 0.0
    for z in np.flatnonzero(pz > 1e-15):
        h_post += pz[z] * entropy(joint[:, z] / pz[z])
    return max(0.0, h_prior - h_post)


def first_best(scores: Sequence[float]) -> int:
    """The index of the largest score, the first of ties (rounding: ties broken by order, not by
    floating-point noise)."""
    return int(np.argmax(np.round(scores, 12)))


def cusum_update(stat: np.ndarray, log_ev: np.ndarray, decided: int) -> np.ndarray:
    """Page's CUSUM of the log-likelihood ratio of each object against the decided one:
    S_o <- max(0, S_o + log p_o(z) - log p_decided(z)); S_decided stays 0. A swap to o shows as
    S_o climbing; evidence for the decided object resets it towards 0 instead of banking it."""
    out = np.maximum(0.0, stat + log_ev - log_ev[decided])
    out[decided] = 0.0
    return out
