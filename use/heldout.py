"""`python -m use library-heldout`: the library's models scored on runs they never saw.

For every transition <s, a, rho, s'> of each given run's experience table, the log-probability
log p_o(s' | s, a, rho) under every object's model o, with identification's forward model
(use.belief.outcomes). Printed per run and model as the mean per action type (nats, higher
is better, 0 perfect): whether a run's own object's model predicts it better than the others'
(which identification needs). Pure scoring: no simulator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from atglab.errors import AtgError, one_line
from atglab.manifest import ManifestError, read_manifest
from atglab.objects import DEFAULT_OBJECT
from atglab.parts import TableError, read_table
from learn.library import DEFAULT_LIBRARY, load_library
from use.belief import BeliefConfig, Library, outcomes


@dataclass(frozen=True)
class HeldOut:
    run_id: str
    run_object: str
    model: str
    action: str
    transitions: int
    mean_log_p: float


def transition_log_p(
    lib: Library,
    obj: int,
    rows: Sequence[tuple[str, str, Sequence[float], str]],
    cfg: BeliefConfig,
) -> list[float]:
    """log p_obj(s' | s, a, rho) of each (s, a, rho, s'); aspects outside the vocabulary are
    UNKNOWN, as in identification."""
    out = []
    for s, action, rho, s2 in rows:
        p = outcomes(lib, obj, lib.vocab[lib.index(s)], action, tuple(rho), cfg)
        out.append(math.log(float(p[lib.index(s2)])))
    return out


def score_runs(lib: Library, runs: Sequence[Path], cfg: BeliefConfig) -> list[HeldOut]:
    results = []
    for run in runs:
        try:
            manifest = read_manifest(Path(run))
            table = read_table(Path(run), "experiences").sort_by("step")
        except (ManifestError, TableError) as exc:
            raise AtgError(one_line(exc)) from None
        run_object = str(manifest.config.get("world", {}).get("object", DEFAULT_OBJECT))
        rows = list(
            zip(
                table.column("aspect_before").to_pylist(),
                table.column("action").to_pylist(),
                table.column("rho").to_pylist(),
                table.column("aspect_after").to_pylist(),
                strict=True,
            )
        )
        for o, name in enumerate(lib.objects):
            logs = transition_log_p(lib, o, rows, cfg)
            for action in sorted({r[1] for r in rows}):
                values = [v for v, r in zip(logs, rows, strict=True) if r[1] == action]
                results.append(
                    HeldOut(
                        manifest.run_id,
                        run_object,
                        name,
                        action,
                        len(values),
                        float(np.mean(values)),
                    )
                )
    return results


def add_command(subparsers) -> None:
    parser = subparsers.add_parser(
        "library-heldout",
        help="mean log-likelihood of held-out runs' transitions under each library model",
        description=__doc__.split("\n")[0],
    )
    parser.add_argument(
        "run_dirs",
        type=Path,
        nargs="+",
        metavar="RUN_DIR",
        help="run folders the library's models never saw (their experiences are scored)",
    )
    parser.add_argument(
        "--models",
        type=Path,
        default=DEFAULT_LIBRARY,
        help="the library (python -m learn library)",
    )
    parser.set_defaults(run=_run)


def _run(args) -> int:
    cfg = BeliefConfig()
    models = load_library(args.models)
    lib = Library.build({o: (tuple(a for a, _ in m.aspects), m.edges) for o, m in models.items()})
    print("run_id\trun_object\tmodel\taction\ttransitions\tmean_log_p")
    for r in score_runs(lib, args.run_dirs, cfg):
        print(
            f"{r.run_id}\t{r.run_object}\t{r.model}\t{r.action}\t{r.transitions}\t"
            f"{r.mean_log_p:.4f}"
        )
    return 0
