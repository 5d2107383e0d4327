"""Learning curves of one run: model error and the learner's state after every action.

A run's experiences are replayed one at a time through learn's `Model.update`, the code path the
collector ran online, with the run's own reward and learner config. A checkpoint past the end of
an imsl run that stopped by Algorithm 1 carries its final model forward; a run that simply has
fewer actions than asked is an error, never silently extended.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from analyze.scores.forward_model import SERIES_TAGS, Queries
from analyze.scores.forward_model import score as forward_score
from analyze.scores.model_error import model_error
from atglab.config_io import ConfigError
from atglab.errors import AtgError
from atglab.manifest import ManifestError, manifest_path, read_manifest
from atglab.parts import TableError, read_table
from learn import LearnerConfig, Model, ReplayError, stored_config, validate

if TYPE_CHECKING:
    from learn._replay import ExperienceLog  # the type `learn.validate` returns

EdgeKey = tuple[str, str, str]  # (aspect_from, action, aspect_to)


def edge_name(edge: EdgeKey) -> str:
    """'ARtag:0 ARtag:4' -ORBIT-> 'ARtag:1 ARtag:4'."""
    return f"'{edge[0]}' -{edge[1]}-> '{edge[2]}'"


class TraceError(AtgError, ValueError):
    """A run cannot be traced as asked (unreadable, or too short for a checkpoint)."""


@dataclass(frozen=True)
class RunInfo:
    """What analyze needs from a run's manifest.json (written by the collector)."""

    path: Path
    run_id: str
    seed: int
    policy: str
    actions: tuple[str, ...]
    steps: int  # the step budget asked for
    status: str  # running | complete | interrupted
    steps_committed: int
    reward: str
    config: dict  # the collect config as stored (plain JSON)
    learner: LearnerConfig


def read_run_info(run_dir: Path) -> RunInfo:
    """RUN_DIR/manifest.json via atglab.manifest; TraceError (one line) if missing or unusable."""
    try:
        manifest = read_manifest(run_dir)
    except ManifestError as exc:
        raise TraceError(str(exc)) from exc
    try:
        learner = stored_config(manifest.extra.get("learner", {}), "extra.learner")
    except (ConfigError, TypeError, AttributeError) as exc:
        where = manifest_path(run_dir)
        raise TraceError(f"{where}: field 'extra.learner' is unusable ({exc})") from exc
    return RunInfo(
        path=Path(run_dir),
        run_id=manifest.run_id,
        seed=manifest.seed,
        policy=manifest.policy,
        actions=tuple(manifest.actions),
        steps=manifest.steps,
        status=manifest.status,
        steps_committed=manifest.steps_committed,
        reward=manifest.reward,
        config=manifest.config,
        learner=learner,
    )


@dataclass(frozen=True, eq=False)
class RunTrace:
    """Per-action series of one replayed run; index i is the state after i + 1 actions."""

    run_id: str
    reward_fn: str
    reward: np.ndarray  # immediate intrinsic reward of action i
    value: np.ndarray  # the updated f(s, a, s') of action i's edge
    edges: np.ndarray  # edges in the ATG (all action types) after action i
    orbit_edges: np.ndarray  # ORBIT edges among them
    mean_q: np.ndarray  # mean f(s, a, s') over all edges after action i
    converged: np.ndarray  # Algorithm 1's stop test (every f < epsilon) after action i
    error: np.ndarray | None  # model error after action i (None: traced without truth)
    truth_found: np.ndarray | None  # ground-truth ORBIT edges discovered after action i
    final_q: Mapping[EdgeKey, float]
    snapshots: Mapping[int, Mapping[EdgeKey, float]] = field(default_factory=dict)
    reproduces_log: bool = True  # the replayed reward/value equal the logged columns
    # Forward-model scores (analyze.scores.forward_model), e.g. "orbit_ll", "orbit_kl": one entry
    # per action, NaN between the actions they were computed after (every `forward_every`, and
    # last).
    forward: Mapping[str, np.ndarray] = field(default_factory=dict)
    # Ground-truth edges of every action type discovered after action i (None: not asked).
    all_truth_found: np.ndarray | None = None
    # The learned ORBIT edges' mean theta after the last action.
    final_orbit_means: Mapping[tuple[str, str], float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.reward)
        if n == 0:
            raise ValueError("RunTrace needs at least one action")
        series = [self.value, self.edges, self.orbit_edges, self.mean_q, self.converged]
        series += [s for s in (self.error, self.truth_found) if s is not None]
        series += list(self.forward.values())
        series += [self.all_truth_found] if self.all_truth_found is not None else []
        if any(len(s) != n for s in series):
            raise ValueError("RunTrace series must all have one entry per action")

    @property
    def n(self) -> int:
        """Actions executed (and replayed)."""
        return len(self.reward)

    @property
    def stop_step(self) -> int | None:
        """Actions after which Algorithm 1's stop test first held, None if it never did."""
        hits = np.flatnonzero(self.converged)
        return int(hits[0]) + 1 if hits.size else None

    def index(self, actions: int) -> int:
        """Index of the state after `actions` actions, carrying a converged final model forward."""
        if actions < 1:
            raise TraceError(f"checkpoint {actions}: must be at least 1 action")
        if actions <= self.n:
            return actions - 1
        if self.converged[-1]:
            return self.n - 1  # stopped by Algorithm 1: the model stays as it ended
        raise TraceError(
            f"run {self.run_id}: has {self.n} actions and did not stop by convergence, so it "
            f"says nothing about {actions} actions"
        )

    def at(self, name: str, checkpoints: Iterable[int]) -> np.ndarray:
        """Series `name` (error, edges, orbit_edges, mean_q, truth_found) at each checkpoint."""
        series = self._series(name)
        return np.array([series[self.index(k)] for k in checkpoints])

    def curve(self, name: str, length: int) -> np.ndarray:
        """Series `name` over actions 1..length as floats, carried forward past the end.

        `reward` and `value` describe executed actions, so they are NaN past the end instead.
        """
        series = self._series(name).astype(float)
        if length <= self.n:
            return series[:length]
        if name in ("reward", "value"):
            return np.concatenate([series, np.full(length - self.n, np.nan)])
        self.index(length)  # raises unless the run converged
        return np.concatenate([series, np.full(length - self.n, series[-1])])

    def q_at(self, actions: int) -> Mapping[EdgeKey, float]:
        """f(s, a, s') of every edge after `actions` actions (a snapshot taken while tracing)."""
        if self.index(actions) == self.n - 1:
            return self.final_q
        if actions not in self.snapshots:
            raise TraceError(f"run {self.run_id}: no value snapshot at {actions} actions")
        return self.snapshots[actions]

    def _series(self, name: str) -> np.ndarray:
        if name in self.forward:
            return self.forward[name]
        series = getattr(self, name, None) if name in _SERIES else None
        if series is None:
            raise TraceError(f"run {self.run_id}: no series {name!r} (traced without truth?)")
        return series


_SERIES = (
    "reward",
    "value",
    "edges",
    "orbit_edges",
    "mean_q",
    "converged",
    "error",
    "truth_found",
    "all_truth_found",
)


def error_trace(
    log: ExperienceLog,
    reward: str,
    config: LearnerConfig,
    truth: Mapping[tuple[str, str], float] | None = None,
    snapshot_at: Iterable[int] = (),
    forward: Sequence[Queries] = (),
    forward_every: int = 50,
    truth_edges: Iterable[EdgeKey] | None = None,
) -> RunTrace:
    """Replay `log` one experience at a time and record the per-action series.

    `truth` maps each true ORBIT edge (s, s') to its mean theta; without it the error series are
    None. `snapshot_at` lists action counts at which to copy every edge's f (for heatmaps).
    `forward` are held-out queries (analyze.scores.forward_model); each gets a log-likelihood and a
    KL series per scored density ("orbit_ll", "orbit_kl" for the plug-in Gaussian,
    "orbit_student_ll", "orbit_student_kl" for the posterior predictive, ...), scored after every
    `forward_every` actions and the last.
    `truth_edges` (every true (s, a, s'), all action types) adds the `all_truth_found` series.
    """
    n = log.n
    true_edges = set(truth_edges) if truth_edges is not None else None
    all_found = np.empty(n, dtype=np.int64) if true_edges is not None else None
    n_all = 0
    wanted = {int(k) for k in snapshot_at}
    model = Model(config, reward)
    rewards, values, mean_q = np.empty(n), np.empty(n), np.empty(n)
    edges, orbit_edges = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    converged = np.empty(n, dtype=bool)
    error = np.empty(n) if truth is not None else None
    found = np.empty(n, dtype=np.int64) if truth is not None else None
    snapshots: dict[int, dict[EdgeKey, float]] = {}
    scores = _forward_series(forward, n)
    n_orbit = 0
    for i in range(n):
        known = len(model.q.f)
        out = model.update(log.aspect_before[i], log.action[i], log.rho(i), log.aspect_after[i], i)
        f = model.q.f
        new_edge = len(f) > known  # this action added an edge
        n_orbit += new_edge and log.action[i] == "ORBIT"
        if all_found is not None:
            assert true_edges is not None  # all_found exists exactly when it does
            key = (log.aspect_before[i], log.action[i], log.aspect_after[i])
            n_all += new_edge and key in true_edges
            all_found[i] = n_all
        rewards[i], values[i] = out.reward, out.value
        edges[i], orbit_edges[i] = len(f), n_orbit
        mean_q[i] = sum(f.values()) / len(f)
        converged[i] = model.converged()
        if truth is not None:
            assert error is not None and found is not None  # made when truth is given
            means = model.atg.orbit_means()
            error[i] = model_error(means, truth)
            found[i] = sum(key in means for key in truth)
        if i + 1 in wanted:
            snapshots[i + 1] = dict(f)
        if forward and ((i + 1) % forward_every == 0 or i == n - 1):
            _score_forward(model, forward, scores, i)
    logged = (np.array(log.reward, dtype=float), np.array(log.value, dtype=float))
    return RunTrace(
        run_id=log.run_id,
        reward_fn=reward,
        reward=rewards,
        value=values,
        edges=edges,
        orbit_edges=orbit_edges,
        mean_q=mean_q,
        converged=converged,
        error=error,
        truth_found=found,
        final_q=dict(model.q.f),
        snapshots=snapshots,
        reproduces_log=bool(
            np.array_equal(logged[0], rewards) and np.array_equal(logged[1], values)
        ),
        forward=scores,
        all_truth_found=all_found,
        final_orbit_means=dict(model.atg.orbit_means()),
    )


def _forward_series(forward: Sequence[Queries], n: int) -> dict[str, np.ndarray]:
    """An empty (NaN) series per query, scored density and measure: "orbit_ll", "orbit_kl", ..."""
    return {
        f"{q.action.lower()}{tag}_{kind}": np.full(n, np.nan)
        for q in forward
        for tag in SERIES_TAGS.values()
        for kind in ("ll", "kl")
    }


def _score_forward(
    model: Model, forward: Sequence[Queries], scores: dict[str, np.ndarray], i: int
) -> None:
    """Score the model's forward densities on every query after action i, into `scores`."""
    for q in forward:
        for predictive, tag in SERIES_TAGS.items():
            got = forward_score(model.atg, q, predictive=predictive)
            scores[f"{q.action.lower()}{tag}_ll"][i] = got.log_likelihood
            scores[f"{q.action.lower()}{tag}_kl"][i] = got.kl


def trace_run(
    run_dir: Path,
    truth: Mapping[tuple[str, str], float] | None = None,
    snapshot_at: Iterable[int] = (),
    forward: Sequence[Queries] = (),
    truth_edges: Iterable[EdgeKey] | None = None,
) -> tuple[RunInfo, RunTrace]:
    """Read RUN_DIR's manifest and experiences and trace it with the run's reward and config."""
    info = read_run_info(run_dir)
    try:
        log = validate(read_table(run_dir, "experiences"))
    except (TableError, ReplayError) as exc:
        raise TraceError(" ".join(str(exc).split())) from exc
    return info, error_trace(
        log, info.reward, info.learner, truth, snapshot_at, forward, truth_edges=truth_edges
    )
