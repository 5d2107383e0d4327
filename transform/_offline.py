"""Offline derivation: a run's raw tables -> its `features` and `aspects` tables.

The stored frames are replayed through a fresh `Perception` in step order (step -1 first), the
same object and calls the collector uses online. Everything is read, checked and computed before
anything is written, so bad input leaves no partial output.
"""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

import pyarrow as pa

from atglab.config_io import ConfigError, from_dict
from atglab.manifest import manifest_path, read_manifest
from atglab.parts import file_metadata, list_parts, write_part
from transform._perception import Perception
from transform._raw import DeriveError, read_raw_run
from transform._records import PerceptionConfig
from transform._tables import percept_tables

DERIVED_TABLES = ("features", "aspects")


def derive_tables(run_dir: Path, config: PerceptionConfig | None = None) -> dict[str, pa.Table]:
    """The run's features and aspects tables, computed from its frames and wrenches.

    Without `config`, perception is configured as the collector ran it online: from the
    manifest's `extra.perception`, or with the defaults if the run has no such record.
    """
    # The manifest first: its checked reader names a bad field before the tables are read.
    perception = Perception(config or run_perception_config(Path(run_dir)))
    raw = read_raw_run(Path(run_dir))
    percepts = [perception.observe(frame) for frame in raw.sensor_frames()]
    return percept_tables(percepts, raw.run_id)


def run_perception_config(run_dir: Path) -> PerceptionConfig:
    """The PerceptionConfig recorded in RUN_DIR/manifest.json, else the defaults."""
    path = manifest_path(run_dir)
    if not path.exists():
        return PerceptionConfig()
    recorded = read_manifest(run_dir).extra.get("perception")  # ManifestError: one line
    try:
        return PerceptionConfig() if recorded is None else from_dict(PerceptionConfig, recorded)
    except (AttributeError, TypeError, ConfigError) as exc:
        raise DeriveError(f"{path}: field 'extra.perception' is unusable ({exc})") from exc


def existing_outputs(out_dir: Path) -> list[str]:
    return [t for t in DERIVED_TABLES if list_parts(Path(out_dir), t)]


def write_tables(out_dir: Path, tables: dict[str, pa.Table], replace: bool = False) -> None:
    """Write each table as one part, part-00000; `replace` drops any other existing parts."""
    out_dir = Path(out_dir)
    clash = existing_outputs(out_dir)
    if clash and not replace:
        raise DeriveError(f"{clash[0]}: {out_dir / clash[0]} already has parts (use --force)")
    meta = file_metadata(
        _version("atg-lab"), {"mujoco_version": _version("mujoco"), "written_by": "transform"}
    )
    for name, table in tables.items():
        final = write_part(out_dir, name, 0, table, meta)
        for stale in list_parts(out_dir, name):
            if stale != final:
                stale.unlink()


def _version(package: str) -> str:
    # Read from the installed metadata: importing mujoco here would make transform heavy.
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "unknown"
