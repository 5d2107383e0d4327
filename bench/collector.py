"""Collector speed: `python -m collect --steps 500` wall time and its overhead over simulation.

Run as `python -m bench.collector [--steps N] [--pairs K] [--actions SET]`. The overhead ratio
divides the collector's wall time by that of the same action sequence (the logged actions and centre
estimates, same seed) executed with physics and rendering alone (World actions + observe, nothing
else). A shared VM moves one wall time by 5-10 % from run to run, more than the effect measured,
so the bench runs K pairs (collect, then its simulate-only replay, one right after the other) and
prints every pair's ratio and the median; `collect_N` is the median collector wall time. The
first run, which measures memory and `--resume`, is not a pair: it starts cold (the first
collect of a bench took 0.05-0.15 longer in ratio than the later ones, which each follow a
replay as every replay follows a collect). Peak memory
is the collector process's max RSS; `peak_rss_with_recorder_mib` the largest sum of its and its
recording writer's (collect/recorder.py) resident memory, sampled every 50 ms.

`resume_peak_rss` is the max RSS of `--resume` on the same run with its last segment uncommitted
(as a kill during the last commit leaves it): the resume verifies every part and replays every
stored frame through perception, so this is where a resume that held the whole run would show;
`resume_peak_ratio` divides it by the run's own peak (the target is at most 1.1).

Storage: `run_mib`, the whole run folder (tables, checkpoints, recordings, manifest), and
`bytes_per_action_NAME` for each table folder and for the recordings.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from atglab.cli import Parser
from atglab.parts import read_table
from atglab.processes import descendants, process_table
from collect.driver import execute
from collect.settings import action_set, action_set_text
from collect.world import World


def _size(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def storage_lines(run_dir: Path, steps: int) -> list[str]:
    """The run's size on disk, and its bytes per action for each table and for the recordings."""
    lines = [f"run_mib: {_size(run_dir) / 2**20:.1f} MiB"]
    for folder in sorted(p for p in run_dir.iterdir() if p.is_dir()):
        lines.append(f"bytes_per_action_{folder.name}: {_size(folder) / steps:.0f} B")
    recordings = sum(p.stat().st_size for p in run_dir.glob("recording-*.rrd"))
    lines.append(f"bytes_per_action_recordings: {recordings / steps:.0f} B")
    return lines


def simulate_only(run_dir: Path, seed: int) -> float:
    """Wall time of the logged actions with physics and rendering alone."""
    log = read_table(run_dir, "experiences").to_pylist()
    world = World(seed=seed)
    start = time.perf_counter()
    world.observe()
    for row in log:
        execute(world, row["action"], row["rho"], np.asarray(row["centre"]))
        world.observe()
    elapsed = time.perf_counter() - start
    world.close()
    return elapsed


def _tree_rss_mib(pid: int) -> float:
    """The resident memory of `pid` and every process below it, summed (Linux /proc)."""
    total_kib = 0
    for current in {pid} | {child for child, _ in descendants(pid, process_table())}:
        try:
            status = Path(f"/proc/{current}/status").read_text()
        except OSError:
            continue  # gone meanwhile
        total_kib += next(
            (int(line.split()[1]) for line in status.splitlines() if line.startswith("VmRSS:")), 0
        )
    return total_kib / 1024


def _sample_tree_peak(pid: int, peak: list[float], done: threading.Event) -> None:
    while not done.wait(0.05):
        peak[0] = max(peak[0], _tree_rss_mib(pid))


def _measured(command: list[str], tree_peak: list[float] | None = None) -> tuple[float, float]:
    """Wall time (s) and max RSS (MiB) of one child process, measured for it alone; if given,
    `tree_peak[0]` gets the largest sum of its and its own children's (the recording writer's)
    resident memory, sampled every 50 ms."""
    start = time.perf_counter()
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL)
    done = threading.Event()
    sampler = None
    if tree_peak is not None:
        sampler = threading.Thread(target=_sample_tree_peak, args=(proc.pid, tree_peak, done))
        sampler.start()
    _, status, usage = os.wait4(proc.pid, 0)
    done.set()
    if sampler is not None:
        sampler.join()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise subprocess.CalledProcessError(proc.returncode, command)
    return time.perf_counter() - start, usage.ru_maxrss / 1024  # KiB -> MiB


def resume_peak(command: list[str], out: Path) -> tuple[float, float]:
    """Uncommit the run's last segment (its parts stay, as orphans), resume it: wall, peak."""
    manifest_path = out / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    last = manifest["segments"] - 1
    rows = pq.read_metadata(out / "experiences" / f"part-{last:05d}.parquet").num_rows
    manifest.update(segments=last, steps_committed=manifest["steps_committed"] - rows)
    manifest["status"] = "interrupted"
    manifest_path.write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return _measured([*command, "--resume"])


def main() -> None:
    parser = Parser(prog="python -m bench.collector")
    parser.add_argument("--steps", type=int, default=500, help="actions of each collect")
    parser.add_argument("--pairs", type=int, default=3, help="collect + replay pairs (median)")
    parser.add_argument(
        "--actions",
        type=action_set,
        default="orbit,grasp",
        metavar="{orbit|orbit,grasp|orbit,grasp,lift,place}",
        help="the collects' action set (collect's --actions)",
    )
    args = parser.parse_args()
    actions = action_set_text(args.actions)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "runs" / "bench"
        command = _collect_command(args.steps, out, actions)
        tree_peak = [0.0]
        wall, peak = _measured(command, tree_peak)
        resume_wall, resume_rss = resume_peak(command, out)
        # Memory first: the simulate-only replay below takes as long as the run again.
        print(f"peak_rss_mib: {peak:.0f} MiB")
        print(f"peak_rss_with_recorder_mib: {tree_peak[0]:.0f} MiB")
        print(f"resume_{args.steps}: {resume_wall:.1f} s")
        print(f"resume_peak_rss: {resume_rss:.0f} MiB")
        print(f"resume_peak_ratio: {resume_rss / peak:.2f}", flush=True)
        steps = read_table(out, "experiences").num_rows
        # The collector's in-loop time: its wall time less interpreter start-up and imports.
        startup_start = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import collect.collector"], check=True)
        startup = time.perf_counter() - startup_start
        walls, sims, ratios = [], [], []
        for pair in range(args.pairs):
            out = Path(tmp) / "runs" / f"pair{pair}"
            wall, _ = _measured(_collect_command(args.steps, out, actions))
            sim = simulate_only(out, seed=0)
            walls.append(wall)
            sims.append(sim)
            ratios.append((wall - startup) / sim)
            print(f"overhead_ratio_pair{pair}: {ratios[-1]:.2f} ({wall:.1f} s / {sim:.1f} s)")
        print(f"collect_{args.steps}: {statistics.median(walls):.1f} s")
        print(f"collect_steps_done: {steps} actions")
        print(f"collect_startup: {startup:.1f} s")
        print(f"simulate_only_{args.steps}: {statistics.median(sims):.1f} s")
        print(f"overhead_ratio: {statistics.median(ratios):.2f}")
        for line in storage_lines(out, steps):
            print(line)


def _collect_command(steps: int, out: Path, actions: str) -> list[str]:
    return [
        *(sys.executable, "-m", "collect", "--steps", str(steps), "--out", str(out)),
        *("--actions", actions, "--quiet"),
    ]


if __name__ == "__main__":
    main()
