"""`learn replay` on disk: read RUN_DIR/experiences, replay, write the outputs.

Layout (docs/learner.md): tables as parts RUN_DIR/{atg_nodes,atg_edges,values}/part-NNNNN.parquet
with NNNNN the reward's fixed index (diffvar 0, novelty 1, infogain 2), so rewards sit side by side
and `read_parquet('data/runs/*/atg_edges/*.parquet')` reads every run and reward; the graph as
RUN_DIR/atg/REWARD.json and RUN_DIR/atg/REWARD.dot. Nothing is written before the whole table
validated and replayed.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pyarrow.parquet as pq

from atglab.config_io import to_dict
from atglab.errors import one_line
from atglab.manifest import manifest_path, read_manifest
from atglab.parts import file_metadata, read_table, write_bytes_atomic, write_part
from atglab.version import code_version
from atglab.views import refresh_beside, shown_path
from learn._config import LearnerConfig, stored_config
from learn._export import atg_dot, atg_json, tables
from learn._replay import ReplayError, ReplayMismatch, replay, validate, verify
from learn._rewards import REWARDS, get_reward


def load_config(run_dir: Path, config_path: Path | None = None) -> LearnerConfig:
    """The learner config of a run: the JSON file `config_path` if given, else the effective
    config the collector stored in manifest.json under `extra.learner`, else the defaults.
    Raises ReplayError if the JSON is unusable."""
    if config_path is None:
        if not manifest_path(run_dir).exists():
            return LearnerConfig()
        # ManifestError (one line naming the field) if the manifest itself is unusable.
        source, data = manifest_path(run_dir), read_manifest(run_dir).extra.get("learner", {})
        where = "field 'extra.learner' is unusable"
    else:
        source, where = Path(config_path), "unusable learner config"
        try:
            data = json.loads(source.read_text())
        except (OSError, ValueError) as exc:
            raise ReplayError(f"{source}: {where} ({exc})") from exc
    try:
        if not isinstance(data, dict):
            raise ValueError(f"expected an object, got {data!r}")
        return stored_config(data)
    except ValueError as exc:  # config_io.ConfigError is a ValueError
        raise ReplayError(f"{source}: {where} ({exc})") from exc


def replay_run(
    run_dir: Path, reward: str, config: LearnerConfig | None = None, check: bool = False
) -> list[Path]:
    """Replay RUN_DIR/experiences with `reward` and write the outputs; returns the paths written.

    With `check`, also require the logged reward and value columns to equal the replayed ones
    (true when `reward` and `config` are the run's own), else raise ReplayMismatch. Raises
    ReplayError (or atglab.parts.TableError) before writing anything if the input is bad.
    """
    run_dir = Path(run_dir)
    get_reward(reward)  # unknown name: fail before reading
    config = config if config is not None else load_config(run_dir)
    result = replay(validate(read_table(run_dir, "experiences")), reward, config)
    if check:
        problem = verify(result)
        if problem:
            raise ReplayMismatch(f"replay does not reproduce the log: {problem}")
    part = list(REWARDS).index(reward)
    meta = file_metadata(
        code_version(),
        {"reward_fn": reward, "learner_config": json.dumps(to_dict(config), sort_keys=True)},
    )
    written = [write_part(run_dir, name, part, t, meta) for name, t in tables(result).items()]
    for suffix, text in ((".json", atg_json(result)), (".dot", atg_dot(result))):
        path = run_dir / "atg" / f"{reward}{suffix}"
        write_bytes_atomic(path, text.encode())
        written.append(path)
    return written


# ------------------------------------------------------------------------ the CLI
EXIT_MISMATCH = 1  # --check: the replay does not reproduce the logged reward/value


def add_command(subparsers: argparse._SubParsersAction) -> None:
    """Register `replay` with the `python -m learn` parser."""
    parser = subparsers.add_parser(
        "replay", help="rebuild the ATG and value trace from RUN_DIR/experiences"
    )
    parser.add_argument(
        "run_dir", type=Path, metavar="RUN_DIR", help="the run folder, data/runs/RUN_ID"
    )
    parser.add_argument(
        "--reward",
        required=True,
        choices=list(REWARDS),
        help="the reward the values are replayed with (docs/learner.md); the run's own "
        "reproduces its log",
    )
    parser.add_argument(
        "--config",
        type=Path,
        help="learner config JSON (default: the one the run stored in its manifest.json)",
    )
    parser.add_argument(
        "--check", action="store_true", help="fail unless the logged reward/value are reproduced"
    )
    parser.set_defaults(run=_run_command)


def _run_command(args: argparse.Namespace) -> int:
    # Bad input raises an AtgError (ReplayError, ManifestError): one line and exit 2 (cli_main).
    config = load_config(args.run_dir, args.config)
    try:
        written = replay_run(args.run_dir, args.reward, config, check=args.check)
    except ReplayMismatch as exc:  # not bad input: the log disagrees with this learner
        print(f"learn replay: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_MISMATCH
    count = {p.parent.name: pq.read_metadata(p).num_rows for p in written if p.suffix == ".parquet"}
    print(
        f"learn replay: the ATG of {shown_path(args.run_dir)} with reward {args.reward}: "
        f"{count['atg_nodes']} aspects, {count['atg_edges']} edges; wrote"
    )
    for path in written:
        print(f"  {shown_path(path)}")
    refreshed = refresh_beside(args.run_dir, warn=_warn)
    if refreshed:
        print(f"learn replay: {refreshed}")
    return 0


def _warn(message: str) -> None:
    print(f"learn replay: warning: {message}", file=sys.stderr)
