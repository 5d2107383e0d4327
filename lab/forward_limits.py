"""What limits the forward model: sampling designs and edge estimators on the offline world.

    python -m lab forward-limits [--seeds 16] [--truth data/ground_truth] [--out FILE.md]

The learned ATG is scored as a forward model by analyze.scores.forward_model: every ORBIT out-edge
of s is a count x N(theta; mu, Sigma) term of learn.forward.predict, with mu and Sigma the plug-in
fit of the thetas that produced it. The target is imsl's held-out log-likelihood after 250 actions
reaching random's after 500. This study asks how far any *selection rule* can get under that model,
and what else would be needed, by building ATGs that no robot could collect:

- **Designs** (N ORBITs, each aspect s given its share of N in proportion to its width, so the
  robot's travelling costs nothing): the start angle uniform in s (the offline world's draw), and
  theta from
  - `stratified`: the learner's own Sobol coverage sequence of (s, ORBIT), in order (the best a
    uniform design can do: the `plan` rule spends exactly these points, but must travel);
  - `uniform i.i.d.`: uniform theta from the policy stream (the random baseline's draw, but
    without its travelling);
  - `boundary oracle`: the stratified points mapped through the inverse CDF of a density
    1 + H(theta) / mean H, H the *truth's* outcome entropy at (s, theta): more samples where the
    outcome is uncertain, which is what an expected-information-gain rule would aim at (here
    with the truth's boundaries, so an upper bound on such a rule).
- **Estimators**, on ATGs the real learners collected (the default `plan` after 250 actions,
  random after 500): the plug-in fit as scored; every learned edge's Sigma replaced by the
  truth's (the theta variance of that transition over a dense grid: an oracle); and Sigma shrunk
  towards the graph's pooled within-edge variance, ((n - 1) S + k S_pool) / (n - 1 + k), k = 4
  (no truth needed).

Scored with analyze.scores.forward_model and analyze.scores.model_error, mean over seeds 0..seeds-1.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from analyze.scores.forward_model import Queries, orbit_queries
from analyze.scores.forward_model import score as forward_score
from analyze.scores.model_error import model_error
from analyze.truth.ground_truth import DEFAULT_DIR, read_truth
from analyze.truth.offline_world import OfflineWorld, WorldData, load
from atglab.errors import AtgError
from atglab.seeding import Stream, make_rng
from learn import Learner, LearnerConfig, closed_loop
from learn._coverage import Coverage
from learn._model import Model
from learn.forward import ModelEdge, predict

POOL_K = 4.0  # pseudo-degrees of freedom of the pooled variance


def _entropy(queries: Queries) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per aspect: the query thetas (sorted) and the truth's outcome entropy at each."""
    out = {}
    for s, (rho, p, _) in queries.by_aspect.items():
        order = np.argsort(rho[:, 0])
        with np.errstate(divide="ignore", invalid="ignore"):
            h = -np.where(p > 0, p * np.log(np.where(p > 0, p, 1.0)), 0.0).sum(axis=1)
        out[s] = (rho[order, 0], h[order])
    return out


def designed_model(data: WorldData, seed: int, n: int, design: str, entropy=None) -> Model:
    """An ATG of `n` ORBITs from the aspects' start regions, theta by `design` (module doc)."""
    env = OfflineWorld(data, seed)
    model = Model(LearnerConfig(), "meanvar")
    coverage = Coverage(seed, model.spaces, 16, "sobol")
    uniform = make_rng(seed, Stream.POLICY)  # as the random baseline draws its thetas
    aspects = np.array(data.aspects)
    names = sorted(set(data.aspects))
    share = np.array([np.mean(aspects == s) for s in names])
    counts = np.floor(share * n).astype(int)
    step = 0
    for s, k in zip(names, counts, strict=True):
        for _ in range(k):
            phi = env.start_in(s)
            if design == "uniform i.i.d.":
                theta = float(uniform.uniform(-math.pi, math.pi))
            else:
                theta = float(coverage.next(s, "ORBIT")[0])
            if design == "boundary oracle":
                grid, h = entropy[s]
                cdf = np.cumsum(1.0 + h / max(float(h.mean()), 1e-12))
                u = (theta + math.pi) / (2 * math.pi)
                theta = float(np.interp(u, cdf / cdf[-1], grid))
            _, after = env.orbit_outcome(phi, theta)
            model.update(s, "ORBIT", [theta], after, step)
            step += 1
    return model


def truth_edges(data: WorldData, thetas: int = 720) -> dict[tuple[str, str], float]:
    """The truth's theta variance of every ORBIT transition (s, s') over a dense grid."""
    queries = orbit_queries(data, thetas)
    out = {}
    for s, (rho, p, _) in queries.by_aspect.items():
        z = np.exp(1j * rho[:, 0])
        for j, s2 in enumerate(queries.outcomes):
            w = p[:, j]
            if w.sum() <= 0:
                continue
            r = abs(complex((w * z).sum())) / w.sum()
            out[(s, s2)] = 2.0 * (1.0 - r)  # the angular variance, as the edges' (no Bessel)
    return out


def estimator_ll(atg, queries: Queries, estimator: str, truth_var=None) -> float:
    """Held-out log-likelihood of `atg`'s ORBIT edges with Sigma re-estimated (module doc)."""
    edges = [e for e in atg.edges.values() if e.key[1] == "ORBIT"]
    pooled = [e for e in edges if e.n >= 2]
    dof = sum(e.n - 1 for e in pooled)
    pool = sum((e.n - 1) * float(e.sigma[0, 0]) for e in pooled) / max(1, dof)
    by_s: dict[str, list[ModelEdge]] = {}
    for e in edges:
        s, _, s2 = e.key
        var = float(e.sigma[0, 0])
        if estimator == "oracle Sigma" and (s, s2) in truth_var:
            var = truth_var[(s, s2)]
        elif estimator == "pooled Sigma":
            var = pool if e.n < 2 else ((e.n - 1) * var + POOL_K * pool) / (e.n - 1 + POOL_K)
        by_s.setdefault(s, []).append(ModelEdge(s, "ORBIT", s2, e.n, (float(e.mu[0]),), (var,)))
    ll = 0.0
    for s, (rho, p_true, weight) in queries.by_aspect.items():
        p = np.array([predict(by_s.get(s, []), r, queries.outcomes) for r in rho])
        ll += float(weight @ (p_true * np.log(p)).sum(axis=1))
    return ll


def _learned(data: WorldData, config: LearnerConfig, seed: int, steps: int):
    env = OfflineWorld(data, seed)
    aspect = env.reset()
    learner = Learner(config, reward="meanvar", seed=seed)
    for _ in closed_loop(learner, env, aspect, steps):
        pass
    return learner.model.atg


DESIGNS = ("stratified", "uniform i.i.d.", "boundary oracle")
ESTIMATORS = ("plug-in (scored)", "oracle Sigma", "pooled Sigma")


def study(truth_dir: Path, seeds: int) -> str:
    data, truth = load(truth_dir), read_truth(truth_dir)
    queries = orbit_queries(data)
    entropy = _entropy(queries)
    lines = [
        "| design (no travelling) | log-lik @250 | log-lik @500 | error @250 | error @500 |",
        "|---|---|---|---|---|",
    ]
    for design in DESIGNS:
        cells = {}
        for n in (250, 500):
            models = [designed_model(data, s, n, design, entropy) for s in range(seeds)]
            cells[n] = (
                np.mean([forward_score(m.atg, queries).log_likelihood for m in models]),
                np.mean([model_error(m.atg.orbit_means(), truth.orbit) for m in models]),
            )
        lines.append(
            f"| {design} | {cells[250][0]:.3f} | {cells[500][0]:.3f} | "
            f"{cells[250][1]:.3f} | {cells[500][1]:.3f} |"
        )
    truth_var = truth_edges(data)
    learners = [
        ("plan (default) @250", LearnerConfig(), 250),
        ("random @500", LearnerConfig(policy="random"), 500),
    ]
    est = ["", "| estimator of Sigma | " + " | ".join(n for n, _, _ in learners) + " |"]
    est.append("|---" * (len(learners) + 1) + "|")
    atgs = {name: [_learned(data, c, s, k) for s in range(seeds)] for name, c, k in learners}
    for estimator in ESTIMATORS:
        row = [
            np.mean([estimator_ll(a, queries, estimator, truth_var) for a in atgs[name]])
            for name, _, _ in learners
        ]
        est.append(f"| {estimator} | " + " | ".join(f"{v:.3f}" for v in row) + " |")
    bound = -sum(
        float(w @ np.where(p > 0, -p * np.log(np.where(p > 0, p, 1.0)), 0.0).sum(axis=1))
        for _, p, w in queries.by_aspect.values()
    )
    return (
        f"Offline world, {seeds} seeds (0..{seeds - 1}); held-out ORBIT log-likelihood (nats; "
        f"best possible {bound:.3f}) and model error (rad), means over seeds.\n\n"
        + "\n".join(lines + est)
        + "\n"
    )


def add_command(subparsers) -> None:
    parser = subparsers.add_parser(
        "forward-limits",
        help="what limits the forward model: designs and estimators on the offline world",
        description=__doc__.split("\n")[0],
    )
    parser.add_argument(
        "--seeds", type=int, default=16, help="offline-world seeds 0 .. SEEDS-1, means over them"
    )
    parser.add_argument(
        "--truth", type=Path, default=DEFAULT_DIR, help="ground-truth folder (analyze ground-truth)"
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("data/results/forward_limits.md"),
        help="the Markdown table",
    )
    parser.set_defaults(run=_main)


def _main(args) -> int:
    if args.seeds < 1:
        raise AtgError(f"--seeds must be >= 1, got {args.seeds}")
    text = study(args.truth, args.seeds)  # TruthError: one line, exit 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)
    return 0
