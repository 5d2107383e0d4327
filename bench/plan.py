"""Planning action cost against a collect action, measured side by side.

Run as `python -m bench.plan --models data/models [--steps 40] [--episodes 10] [--goal G]`.
Times `python -m collect --steps N --no-recording` (less the interpreter start-up and imports,
over its actions) and `python -m use plan --episodes E --no-recording` (the default planner:
value iteration over the learned ATG with the bearing filter's first step, the surprise trigger
on), whose episodes time their own action loop (choosing and acting, not the episode's set-up:
the world's reset and first view); prints both per action, their ratio, the planning run's
wall time per action set-up included, and what a recording adds to an episode (the same
episodes run again with recordings, as `use plan` writes them by default). Both act in the real
world with online perception; planning adds choosing each action over every candidate, the
collector learning and the Parquet writes.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from atglab.cli import Parser
from atglab.parts import read_table
from bench.side_by_side import collect_action, startup, timed
from learn.library import DEFAULT_LIBRARY
from use.plan import EPISODES


def main() -> None:
    parser = Parser(prog="python -m bench.plan", description=__doc__.split("\n")[0])
    parser.add_argument("--models", type=Path, default=DEFAULT_LIBRARY, help="model library")
    parser.add_argument("--steps", type=int, default=40, help="actions of the collect compared")
    parser.add_argument("--episodes", type=int, default=10, help="planning episodes")
    parser.add_argument("--goal", default="held & tag=2", help="the episodes' goal")
    args = parser.parse_args()
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        start = startup("use.plan, collect.world, transform")
        per_collect, collect_actions = collect_action(tmp, args.steps, start)
        out, recorded = tmp / "plan" / "bench", tmp / "plan" / "recorded"
        plan = [py, "-m", "use", "plan", "--models", str(args.models), "--goal", args.goal]
        plan += ["--episodes", str(args.episodes), "--quiet", "--db", str(tmp / "bench.duckdb")]
        plan_wall = timed([*plan, "--no-recording", "--out", str(out)])
        recorded_wall = timed([*plan, "--out", str(recorded)])  # the same episodes, recorded
        sizes = [p.stat().st_size for p in (recorded / "recordings").glob("*.rrd")]
        episodes = read_table(out, "episodes", schema=EPISODES).to_pylist()
    plan_actions = sum(e["actions"] for e in episodes)
    loop = sum(e["wall_s_per_action"] * e["actions"] for e in episodes)
    per_plan = loop / max(plan_actions, 1)
    per_episode = (plan_wall - start) / args.episodes  # an episode without its recording
    print(f"startup: {start:.1f} s")
    print(f"collect_action: {per_collect:.3f} s ({collect_actions} actions)")
    print(f"plan_action: {per_plan:.3f} s ({plan_actions} actions)")
    print(f"plan_over_collect: {per_plan / per_collect:.2f}")
    print(f"plan_run_per_action: {(plan_wall - start) / max(plan_actions, 1):.3f} s")
    extra = (recorded_wall - plan_wall) / args.episodes
    kb = sum(sizes) / len(sizes) / 1e3
    print(f"recording_per_episode: {extra:.3f} s ({kb:.0f} kB an episode, {per_episode:.2f} s)")


if __name__ == "__main__":
    main()
