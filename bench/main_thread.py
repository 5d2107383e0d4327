"""The collector's main-thread CPU per action: `python -m bench.main_thread [--steps N] [--seed S]
[--actions SET]`.

The main thread is the collector's critical path (docs/collector.md, Speed): whatever it spends
beyond the World calls (physics, rendering, the sensor noise, which a simulate-only replay pays
as well) adds to the wall time one for one. This bench runs one collect in process (ORBIT+GRASP
unless `--actions`, imsl, recordings on unless `--no-recording`) and measures the main thread with
`time.thread_time`, which counts only that thread's own CPU, not its waits for a core or the
GIL: far less sensitive to other jobs than a wall time, though on a loaded VM it still grows
(shared caches, the hypervisor: the World's part, the same code, moved by a quarter between runs
of one day), so compare side by side, or by `main_thread_own_per_world`. The World calls
are timed by wrapping the World's methods (the tag detection that runs inside `World.observe`,
through its `on_rgb` callback, is the collector's work and is counted as such, not as World).

- `main_thread_cpu_ms_per_action`: the main thread's CPU in the loop less its CPU inside the World
  calls, per action (perception, the learner, the rows, the recording's graph snapshots, the
  segment commits' hand-over, the progress bar).
- `main_thread_detect_ms_per_action` (the tag detection, cv2.aruco),
  `main_thread_perception_ms_per_action` (the rest of `Perception.observe`: plane fits, filters,
  aspect), `main_thread_learner_ms_per_action` (select + update),
  `main_thread_log_ms_per_action` (SegmentLog.add: graph snapshots and commits) and
  `main_thread_rest_ms_per_action` (the rest: rows, the loop, the progress bar): its parts.
- `main_thread_world_ms_per_action`: the main thread's CPU inside the World calls (not overhead).
- `main_thread_own_per_world`: the first figure over the last, which load moves much less.
- `main_thread_wait_world_ms_per_action`, `main_thread_wait_own_ms_per_action`: the main
  thread's wall time less its CPU inside the World calls and outside them (waiting for a core,
  the GIL, the renderer's threads): wall-clock figures, for a quiet machine only. The final
  flush, which waits for the last commits, is left out of every figure.
"""

from __future__ import annotations

import functools
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from atglab.cli import Parser
from collect import collector
from collect.checks import load_config
from collect.collector import RunRequest, SegmentLog, collect_run
from collect.settings import action_set
from collect.world import World
from learn import Learner
from transform import Perception


class _Clock:
    """Main-thread CPU seconds (and wall seconds) spent inside wrapped calls, by bucket (nested
    calls of another bucket are moved to theirs: the detection inside World.observe counts as
    detection)."""

    def __init__(self) -> None:
        self.spent: dict[str, float] = {}
        self.wall: dict[str, float] = {}
        # [bucket, CPU start, wall start, CPU and wall taken by nested buckets]
        self._stack: list[list[Any]] = []

    def wrap(self, owner: object, name: str, bucket: str) -> Callable[[], None]:
        original = getattr(owner, name)

        @functools.wraps(original)
        def timed(*args: Any, **kwargs: Any) -> Any:
            self._stack.append([bucket, time.thread_time(), time.perf_counter(), 0.0, 0.0])
            try:
                return original(*args, **kwargs)
            finally:
                _, start, wall_start, nested, nested_wall = self._stack.pop()
                total = time.thread_time() - start
                wall = time.perf_counter() - wall_start
                self.spent[bucket] = self.spent.get(bucket, 0.0) + total - nested
                self.wall[bucket] = self.wall.get(bucket, 0.0) + wall - nested_wall
                if self._stack:
                    self._stack[-1][3] += total
                    self._stack[-1][4] += wall

        setattr(owner, name, timed)
        return lambda: setattr(owner, name, original)


WORLD_CALLS = ("orbit", "grasp", "release", "lift", "place", "observe")


def measure(
    steps: int, seed: int, recording: bool, actions: tuple[str, ...] = action_set("orbit,grasp")
) -> tuple[dict[str, float], dict[str, float]]:
    """Main-thread CPU and wall seconds by bucket over one collect's loop (the CPU's dict also
    holds the actions it ran)."""
    clock = _Clock()
    restore = [
        *(clock.wrap(World, name, "world") for name in WORLD_CALLS),
        clock.wrap(Perception, "detect", "detect"),
        clock.wrap(Perception, "observe", "perception"),
        clock.wrap(Learner, "select", "learner"),
        clock.wrap(Learner, "update", "learner"),
        clock.wrap(SegmentLog, "add", "log"),
        clock.wrap(SegmentLog, "flush", "flush"),  # the end: waits for the last commits
        clock.wrap(collector, "_loop", "loop"),
    ]
    try:
        with tempfile.TemporaryDirectory() as tmp:
            request = RunRequest(
                out=Path(tmp) / "bench",
                steps=steps,
                seed=seed,
                policy="imsl",
                actions=actions,
                config=load_config(None),
                recording=recording,
                progress=False,
            )
            outcome = collect_run(request)
    finally:
        for undo in restore:
            undo()
    return {**clock.spent, "actions": outcome.manifest.steps_committed}, clock.wall


def main() -> None:
    parser = Parser(prog="python -m bench.main_thread")
    parser.add_argument("--steps", type=int, default=500, help="actions of the collect")
    parser.add_argument("--seed", type=int, default=0, help="collect seed")
    parser.add_argument(
        "--actions",
        type=action_set,
        default="orbit,grasp",
        metavar="{orbit|orbit,grasp|orbit,grasp,lift,place}",
        help="the collect's action set (collect's --actions)",
    )
    parser.add_argument(
        "--no-recording", dest="recording", action="store_false", help="collect without recordings"
    )
    args = parser.parse_args()
    spent, wall = measure(args.steps, args.seed, args.recording, args.actions)
    n = spent.pop("actions")
    per = {name: seconds / n * 1e3 for name, seconds in spent.items()}
    own = sum(v for k, v in per.items() if k not in ("world", "flush"))
    print(f"main_thread_cpu_ms_per_action: {own:.2f} ms")
    for name in ("detect", "perception", "learner", "log"):
        print(f"main_thread_{name}_ms_per_action: {per.get(name, 0.0):.2f} ms")
    print(f"main_thread_rest_ms_per_action: {per.get('loop', 0.0):.2f} ms")
    world = per.get("world", 0.0)
    print(f"main_thread_world_ms_per_action: {world:.2f} ms")
    print(f"main_thread_own_per_world: {own / world:.3f}")
    # Wall time less CPU: the main thread waiting (for a core, the GIL, the renderer's threads).
    # A wall-clock figure: meaningful on a quiet machine only.
    waits = {name: (wall[name] - spent[name]) / n * 1e3 for name in wall}
    own_wait = sum(v for k, v in waits.items() if k not in ("world", "flush"))
    print(f"main_thread_wait_world_ms_per_action: {waits.get('world', 0.0):.2f} ms")
    print(f"main_thread_wait_own_ms_per_action: {own_wait:.2f} ms")
    print(f"main_thread_actions: {n:.0f} actions")


if __name__ == "__main__":
    main()
