"""`python -m use identify`: which catalogue object is in front of the robot? (docs/objects.md)

Each episode places a seeded hidden object before the real simulator and perception; every object
keeps its own filter (use.ring_belief) and the robot picks actions by expected information gain
(or at random, --policy random) until one object reaches the threshold or the budget ends. Then
the monitor tests the decision for --monitor actions and flags a swap by CUSUM (use.swap_filter).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa

from atglab.cli import add_options, from_args
from atglab.errors import AtgError
from atglab.objects import get_object
from atglab.parts import file_metadata, write_bytes_atomic, write_part
from atglab.seeding import Stream, make_rng
from atglab.version import code_version
from atglab.views import DEFAULT_DB, add_folder_views
from learn.library import DEFAULT_LIBRARY, load_library
from use import ring_belief
from use.belief import Library
from use.episode import EpisodeResult, IdentifyConfig, run_episode
from use.recording import write_episode_recording

DEFAULT_ROOT = Path("data/identify")

EPISODES = pa.schema(
    [
        ("episode", pa.int64()),
        ("policy", pa.string()),
        ("seed", pa.int64()),
        ("object", pa.string()),  # the hidden object
        ("decision", pa.string()),  # the most probable object when the episode stopped
        ("decided", pa.bool_()),  # it reached the threshold (else the budget ended it)
        ("correct", pa.bool_()),
        ("actions", pa.int64()),  # actions until the decision
        ("final_belief", pa.list_(pa.float64())),  # per object, in `objects` order
        ("objects", pa.list_(pa.string())),
        ("swap_to", pa.string()),  # null without a swap
        ("flagged", pa.bool_()),  # the monitor flagged a swap
        ("flag_delay", pa.int64()),  # actions after the decision (the swap) until the flag
        ("monitor_actions", pa.int64()),
        ("wall_s_per_action", pa.float64()),  # wall time per executed action, incl. choosing
    ]
)
TRACE = pa.schema(
    [
        ("episode", pa.int64()),
        ("t", pa.int64()),  # 0 = the first view, k = after the k-th action
        ("phase", pa.string()),  # start | identify | monitor
        ("action", pa.string()),
        ("rho", pa.list_(pa.float64())),
        ("aspect_before", pa.string()),
        ("aspect_after", pa.string()),
        ("gain", pa.float64()),  # expected information gain of the chosen action (nats)
        ("surprise", pa.float64()),  # -log p(z) under the decided/most probable object's model
        # Monitor only: the largest CUSUM of log p_o(z) - log p_decided(z) over the other objects.
        ("cusum", pa.float64()),
        ("belief", pa.list_(pa.float64())),  # object marginal after this step
        ("true_object", pa.string()),
        ("map_object", pa.string()),
    ]
)


def episode_plan(
    objects: Sequence[str], episodes: int, seed: int, swap: bool
) -> list[tuple[int, int, str, str | None]]:
    """(episode, world seed, hidden object, swap-to) for each episode: objects in turn, so each
    gets episodes // len(objects) or one more; world seeds and swap partners from the seed."""
    rng = make_rng(seed, Stream.IDENTIFY, 0)
    plan = []
    for k in range(episodes):
        hidden = objects[k % len(objects)]
        world_seed = int(rng.integers(0, 2**31))
        other = None
        if swap:
            others = [o for o in objects if o != hidden]
            other = others[int(rng.integers(len(others)))]
        plan.append((k, world_seed, hidden, other))
    return plan


def write_outputs(out: Path, results: list[EpisodeResult], summary: dict) -> None:
    meta = file_metadata(code_version(), {"summary": json.dumps(summary, sort_keys=True)})
    episodes = pa.Table.from_pylist([r.episode for r in results], schema=EPISODES)
    trace = pa.Table.from_pylist([row for r in results for row in r.trace], schema=TRACE)
    write_part(out, "episodes", 0, episodes, meta, schema=EPISODES)
    write_part(out, "belief_trace", 0, trace, meta, schema=TRACE)
    write_bytes_atomic(out / "summary.json", (json.dumps(summary, indent=2) + "\n").encode())


def summarise(results: list[EpisodeResult], cfg: IdentifyConfig) -> dict:
    rows = [r.episode for r in results]
    n = len(rows)
    actions = [r["actions"] for r in rows]
    out = {
        "policy": cfg.policy,
        "episodes": n,
        "accuracy": sum(r["correct"] for r in rows) / n if n else None,
        "decided": sum(r["decided"] for r in rows),
        "median_actions": float(np.median(actions)) if n else None,
        "mean_actions": float(np.mean(actions)) if n else None,
        "wall_s_per_action": (
            float(np.median([r["wall_s_per_action"] for r in rows])) if n else None
        ),
        "threshold": cfg.threshold,
        "budget": cfg.budget,
        "actions": list(cfg.actions),
        "cusum_h": cfg.cusum_h,
        "orbit_candidates": cfg.orbit_candidates,
        "monitor": cfg.monitor,
        "localise": cfg.localise,
    }
    if cfg.monitor:
        swapped = [r for r in rows if r["swap_to"] is not None]
        plain = [r for r in rows if r["swap_to"] is None]
        if swapped:
            delays = [r["flag_delay"] for r in swapped if r["flagged"]]
            out["swap_episodes"] = len(swapped)
            out["swaps_flagged"] = len(delays)
            out["swaps_flagged_within_3"] = sum(d <= 3 for d in delays)
            out["median_flag_delay"] = float(np.median(delays)) if delays else None
        if plain:
            out["no_swap_episodes"] = len(plain)
            out["false_alarms"] = sum(r["flagged"] for r in plain)
    return out


def refresh_identify_views(db_path: Path, root: Path) -> None:
    """DuckDB views over every identification folder under `root` (next to the run views)."""
    add_folder_views(
        db_path, root, {"identify_episodes": "episodes", "identify_trace": "belief_trace"}
    )


def add_command(subparsers) -> None:
    parser = subparsers.add_parser(
        "identify",
        help="identify hidden objects with the learned ATGs (belief space, info gain)",
        description=__doc__.split("\n")[0],
    )
    parser.add_argument(
        "--models", type=Path, default=DEFAULT_LIBRARY, help="the library (python -m learn library)"
    )
    parser.add_argument(
        "--objects", nargs="+", default=None, help="objects to identify among (default: all)"
    )
    parser.add_argument("--episodes", type=int, default=10, help="episodes")
    parser.add_argument("--seed", type=int, default=0, help="root seed of the episode plan")
    add_options(parser, IdentifyConfig)
    parser.add_argument(
        "--out", type=Path, default=None, help=f"output folder (default: {DEFAULT_ROOT}/POLICY)"
    )
    parser.add_argument(
        "--db", type=Path, default=DEFAULT_DB, help="DuckDB file for the identify_* views"
    )
    parser.add_argument(
        "--no-recording",
        dest="recording",
        action="store_false",
        help="skip the Rerun recordings (one per episode)",
    )
    parser.add_argument("--quiet", action="store_true", help="no ring notes or episode lines")
    parser.set_defaults(run=_run)


def _run(args) -> int:
    cfg = from_args(IdentifyConfig, args)
    if args.episodes < 1 or args.seed < 0:
        raise AtgError("--episodes must be >= 1 and --seed >= 0")
    # A LibraryError or CatalogueError is an AtgError: the dispatcher makes it one line, exit 2.
    models = load_library(args.models, args.objects)
    for name in models:
        get_object(name)  # a model of an object the catalogue no longer has cannot be placed
    if args.swap and len(models) < 2:
        raise AtgError("--swap needs at least two objects")
    lib = Library.build({o: (tuple(a for a, _ in m.aspects), m.edges) for o, m in models.items()})
    # With PLACE every object keeps the filter over its aspects: a ring is the upright object's
    # views only, and a PLACE that turns another face up leaves it behind.
    upright = "PLACE" not in cfg.actions
    rings = ring_belief.RingLibrary(
        lib, tuple(models[o].ring if upright else None for o in lib.objects)
    )
    if not args.quiet:
        for o in lib.objects:
            note = models[o].ring_note if upright else "the filter over its aspects (with PLACE)"
            print(f"{o}: {note}")
    out = args.out or DEFAULT_ROOT / cfg.policy
    plan = episode_plan(lib.objects, args.episodes, args.seed, cfg.swap)
    results = []
    for episode, seed, hidden, swap_to in plan:
        result = run_episode(rings, cfg, episode, seed, hidden, swap_to, keep_frames=args.recording)
        results.append(result)
        if args.recording:
            write_episode_recording(out, result, lib.objects)
        if not args.quiet:
            e = result.episode
            print(
                f"episode {episode}: {hidden} -> {e['decision']} "
                f"({'ok' if e['correct'] else 'WRONG'}) in {e['actions']} actions"
                + (f", swap to {swap_to}: flagged after {e['flag_delay']}" if swap_to else "")
                + (f", false alarm at {e['flag_delay']}" if not swap_to and e["flagged"] else ""),
                flush=True,
            )
    summary = summarise(results, cfg)
    summary["objects"] = list(lib.objects)
    summary["seed"] = args.seed
    summary["models"] = {o: m.run_id for o, m in models.items()}
    write_outputs(out, results, summary)
    refresh_identify_views(args.db, out.parent)
    print(json.dumps(summary, indent=2))
    return 0
