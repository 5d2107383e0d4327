"""`python -m collect --steps 500`: run one trial, log it, learn online.

Thin entry point: parse flags, build the request, call the collector, report.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path

from atglab.argtypes import int_in
from atglab.cli import Parser
from atglab.errors import cli_main
from atglab.manifest import MANIFEST
from atglab.objects import DEFAULT_OBJECT, get_object
from atglab.views import DEFAULT_RUNS, refresh_beside, shown_path
from collect.checks import load_config
from collect.settings import DEFAULT_STEPS, action_set
from learn import POLICIES

MAX_STEPS = 10_000_000  # days of simulation: anything above is a typo, not a budget
MAX_SEED = 2**63 - 1  # stored as int64


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="python -m collect",
        description="Run one trial of the robot learning the ARcube's Aspect Transition Graph, "
        "logging every interaction to Parquet (and Rerun recordings) under --out.",
    )
    parser.add_argument(
        "--steps",
        type=int_in(1, MAX_STEPS),
        default=DEFAULT_STEPS,
        help="number of actions to execute",
    )
    parser.add_argument(
        "--seed",
        type=int_in(0, MAX_SEED),
        default=0,
        help="trial seed: cube placement, noise and policy draws",
    )
    parser.add_argument(
        "--policy",
        choices=POLICIES,
        default="imsl",
        help="imsl: the paper's coverage + value refinement; "
        "random: uniform action type and parameters, memorize",
    )
    parser.add_argument(
        "--actions",
        type=action_set,
        default="orbit,grasp",  # parsed by action_set like a given value
        metavar="{orbit|orbit,grasp|orbit,grasp,lift,place}",
        help="action set: ORBIT only, ORBIT and GRASP, or those with LIFT and PLACE",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="run folder (default: data/runs/RUN_ID, RUN_ID from policy, actions and seed)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted run in --out to exactly what an uninterrupted run writes",
    )
    parser.add_argument("--force", action="store_true", help="overwrite an existing run in --out")
    parser.add_argument(
        "--no-recording",
        dest="recording",
        action="store_false",
        help="skip the Rerun .rrd recordings (Parquet only)",
    )
    parser.add_argument(
        "--config",
        type=Path,
        default=None,
        help="TOML file for everything else (commit_every, reward, [world.*], "
        "[learner]); see docs/collector.md",
    )
    parser.add_argument(
        "--object",
        default=None,
        metavar="NAME",
        help="catalogue object in front of the robot (default: the config's world.object, "
        f"{DEFAULT_OBJECT}); see docs/objects.md",
    )
    parser.add_argument(
        "--catalogue",
        type=Path,
        default=None,
        metavar="FILE",
        help="object catalogue TOML (default: the package's atglab/objects.toml)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


def default_run_id(
    policy: str, actions: tuple[str, ...], seed: int, obj: str = DEFAULT_OBJECT
) -> str:
    run_id = f"{policy}-{'-'.join(a.lower() for a in actions)}-seed{seed}"
    # The ARcube's runs keep the names they always had; another object leads its run's name.
    return run_id if obj == DEFAULT_OBJECT else f"{obj}-{run_id}"


def main(argv: list[str] | None = None) -> int:
    """Exit 0 complete, 130 interrupted, 2 with one line `collect: error: ...` on bad input."""
    return cli_main("collect", _main, argv)


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.resume and args.force:
        parser.error("--resume and --force exclude each other")
    # Import the heavy parts only once the flags are known to be good.
    from collect.collector import RunRequest, collect_run

    config = _with_object(load_config(args.config), args.object, args.catalogue)
    obj = config.world.object
    out = args.out or DEFAULT_RUNS / default_run_id(args.policy, args.actions, args.seed, obj)
    request = RunRequest(
        out=out,
        steps=args.steps,
        seed=args.seed,
        policy=args.policy,
        actions=args.actions,
        config=config,
        recording=args.recording,
        resume=args.resume,
        force=args.force,
        progress=not args.quiet,
    )
    outcome = collect_run(request)
    manifest = outcome.manifest
    refreshed = refresh_beside(out, warn=_warn)
    if outcome.interrupted:
        if not (out / MANIFEST).exists():
            print("collect: interrupted before the first action; nothing written", file=sys.stderr)
        else:
            print(
                f"interrupted after {manifest.steps_committed} actions; continue with: "
                f"python -m collect --resume --out {out} (and the same flags)",
                file=sys.stderr,
            )
            if refreshed:
                print(refreshed, file=sys.stderr)
        return 130
    print(f"{manifest.status}: {manifest.steps_committed} actions in {shown_path(out)}")
    if refreshed:
        print(refreshed)
    print(next_commands(out, args.recording))
    return 0


def next_commands(out: Path, recording: bool) -> str:
    """What a finished run is for, as the commands that do it."""
    run = shown_path(out)
    lines = [
        ("score", f"python -m analyze score {run}", "the learned ATG against the ground truth"),
        ("report", f"python -m analyze report {run}", "the run on one HTML page"),
    ]
    if recording:
        lines.append(("scrub", f"rerun {run}/*.rrd", "step through the run in the Rerun viewer"))
    width = max(len(command) for _, command, _ in lines)
    return "next:\n" + "\n".join(
        f"  {name:<6} {command:<{width}}  {why}" for name, command, why in lines
    )


def _with_object(config, name: str | None, catalogue: Path | None):
    """The config with --object / --catalogue applied (checked before anything is written)."""
    if name is None and catalogue is None:
        return config
    world = config.world
    cat = str(catalogue) if catalogue is not None else world.catalogue
    name = name or world.object
    get_object(name, cat or None)  # one line naming the file, the object or the field
    return dataclasses.replace(config, world=dataclasses.replace(world, object=name, catalogue=cat))


def _warn(message: str) -> None:
    print(f"collect: warning: {message}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
