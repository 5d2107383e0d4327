"""Collector speed beside other work: `python -m collect` quiet and beside busy processes.

Run as `python -m bench.load [--steps N] [--busy B] [--rounds R] [--policy P ...] [--tree DIR ...]`.
Each round times one collect of N actions per variant on the quiet machine, then again while B
busy processes (plain Python loops, as any other job on a laptop or a shared node would be) run
beside it; variants alternate inside a round so that they see the same machine. A variant is a
background policy of this tree (`ATGLAB_BACKGROUND`, collect/background.py) or another source
tree of the project (`--tree`, e.g. a `git worktree` of an older commit), run with this venv.
A run that has not finished after `--timeout` seconds is stopped and counted at the timeout
(printed with `>=`).

Prints, per variant, `collect_quiet_V` and `collect_loaded_V` (median s), `loaded_over_quiet_V`,
and `quiet_F_over_V`, `loaded_F_over_V`: the first variant F's time over each other's.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

_HERE = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Variant:
    name: str
    tree: Path
    policy: str | None  # ATGLAB_BACKGROUND, None: the tree's default


@contextmanager
def busy(count: int):
    """`count` CPU-bound processes for the duration."""
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(count)]
    try:
        time.sleep(0.5)  # let them reach the CPU
        yield
    finally:
        for proc in procs:
            proc.kill()
            proc.wait()


def timed_collect(variant: Variant, steps: int, out: Path, timeout: float) -> tuple[float, bool]:
    """Wall time of one collect and whether it finished within `timeout`."""
    env = dict(os.environ, PYTHONPATH=str(variant.tree))
    env.pop("ATGLAB_BACKGROUND", None)
    if variant.policy is not None:
        env["ATGLAB_BACKGROUND"] = variant.policy
    command = [sys.executable, "-m", "collect", "--steps", str(steps), "--out", str(out)]
    start = time.perf_counter()
    proc = subprocess.Popen(
        [*command, "--quiet"], cwd=variant.tree, env=env, stdout=subprocess.DEVNULL
    )
    try:
        code = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return timeout, False
    if code != 0:
        raise subprocess.CalledProcessError(code, command)
    return time.perf_counter() - start, True


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.load", description=__doc__)
    parser.add_argument("--steps", type=int, default=100, help="actions per collect (default 100)")
    parser.add_argument("--busy", type=int, default=2, help="busy processes beside (default 2)")
    parser.add_argument(
        "--rounds", type=int, default=2, help="rounds, medians over them (default 2)"
    )
    parser.add_argument(
        "--policy",
        action="append",
        default=[],
        help="a background policy of this tree to time (repeatable; default: the tree's default)",
    )
    parser.add_argument(
        "--tree",
        action="append",
        type=Path,
        default=[],
        help="another source tree to time beside this one (repeatable; default none)",
    )
    parser.add_argument(
        "--timeout", type=float, default=600.0, help="seconds before a run is stopped (default 600)"
    )
    args = parser.parse_args()
    variants = [Variant(p, _HERE, p) for p in args.policy] or [Variant("this", _HERE, None)]
    variants += [Variant(t.name, t.resolve(), None) for t in args.tree]
    times: dict[tuple[str, str], list[float]] = {}
    censored: set[tuple[str, str]] = set()
    with (
        tempfile.TemporaryDirectory() as tmp,
        tqdm(total=args.rounds * len(variants) * 2, unit="run") as bar,
    ):
        for round_ in range(args.rounds):
            for load in ("quiet", "loaded"):
                for variant in variants:
                    out = Path(tmp) / f"{variant.name}-{load}-{round_}"
                    with busy(args.busy if load == "loaded" else 0):
                        wall, finished = timed_collect(variant, args.steps, out, args.timeout)
                    times.setdefault((variant.name, load), []).append(wall)
                    if not finished:
                        censored.add((variant.name, load))
                    bar.update(1)
    median = {key: statistics.median(values) for key, values in times.items()}
    first = variants[0].name
    for variant in variants:
        v = variant.name
        for load in ("quiet", "loaded"):
            sign = ">=" if (v, load) in censored else ""
            print(f"collect_{load}_{v}: {sign}{median[(v, load)]:.1f} s")
        print(f"loaded_over_quiet_{v}: {median[(v, 'loaded')] / median[(v, 'quiet')]:.2f}")
        if v != first:
            for load in ("quiet", "loaded"):
                print(f"{load}_{first}_over_{v}: {median[(first, load)] / median[(v, load)]:.2f}")


if __name__ == "__main__":
    main()
