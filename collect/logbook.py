"""A run's folder on disk: manifest, Parquet parts, world checkpoints, and the commit protocol.

A segment commits in this order: its Parquet parts, the world checkpoint, its recording, and last
the manifest, each written under a temporary name and renamed into place. The manifest is the
commit point: whatever carries a segment index at or past its `segments` count is an orphan of
an interrupted commit, removed on --resume and rewritten identically.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from atglab.errors import AtgError
from atglab.parts import TableError, list_parts, read_table, write_bytes_atomic, write_part

MANIFEST = "manifest.json"
RAW_TABLES = ("experiences", "frames", "wrenches", "poses")
_INDEXED = re.compile(r"^(?:part|recording|state)-(\d{5})\.")


class RunError(AtgError, ValueError):
    """The run folder cannot be used as asked (exists, mismatched, corrupt)."""


@dataclass
class Manifest:
    run_id: str
    seed: int
    policy: str
    reward: str
    actions: list[str]
    steps: int
    commit_every: int
    recording: bool
    config: dict[str, Any]
    code_version: str
    schema_version: str
    mujoco_version: str
    status: str = "running"  # running | complete | interrupted
    steps_committed: int = 0
    segments: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> str:
        return json.dumps(self.__dict__, indent=2, sort_keys=True) + "\n"

    @classmethod
    def from_json(cls, text: str, path: Path) -> Manifest:
        try:
            data = json.loads(text)
            return cls(**data)
        except (json.JSONDecodeError, TypeError) as exc:
            raise RunError(f"{path}: not a valid manifest ({exc})") from exc

    def identity(self) -> dict[str, Any]:
        """What must match for --resume to continue this run."""
        return {
            "seed": self.seed,
            "policy": self.policy,
            "reward": self.reward,
            "actions": self.actions,
            "steps": self.steps,
            "commit_every": self.commit_every,
            "recording": self.recording,
            "config": self.config,
            "code_version": self.code_version,
            "schema_version": self.schema_version,
            "mujoco_version": self.mujoco_version,
        }


class RunDir:
    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    @property
    def manifest_path(self) -> Path:
        return self.path / MANIFEST

    def read_manifest(self) -> Manifest:
        if not self.manifest_path.exists():
            raise RunError(f"{self.manifest_path}: no manifest, nothing to resume")
        return Manifest.from_json(self.manifest_path.read_text(), self.manifest_path)

    def write_manifest(self, manifest: Manifest) -> None:
        self.path.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(self.manifest_path, manifest.to_json().encode())

    def checkpoint_path(self, segment: int) -> Path:
        return self.path / "checkpoints" / f"state-{segment:05d}.json"

    def recording_path(self, segment: int) -> Path:
        return self.path / f"recording-{segment:05d}.rrd"

    def commit(
        self,
        manifest: Manifest,
        segment: int,
        tables: dict[str, pa.Table],
        checkpoint: dict[str, Any],
        metadata: dict[str, str],
        write_recording=None,
    ) -> None:
        """Commit one segment; `manifest` is updated (steps and segments) and written last."""
        for name, table in tables.items():
            write_part(self.path, name, segment, table, metadata)
        ckpt = self.checkpoint_path(segment)
        ckpt.parent.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(ckpt, json.dumps(checkpoint, sort_keys=True).encode())
        if write_recording is not None:
            write_recording(self.recording_path(segment))
        manifest.segments = segment + 1
        manifest.steps_committed += tables["experiences"].num_rows
        self.write_manifest(manifest)

    def verify(self, manifest: Manifest) -> dict[str, pa.Table]:
        """Read back every committed part of the raw tables; a corrupt one is a RunError."""
        out = {}
        for name in RAW_TABLES:
            committed = [
                p
                for p in list_parts(self.path, name)
                if int(_INDEXED.match(p.name).group(1)) < manifest.segments
            ]
            if len(committed) != manifest.segments:
                raise RunError(
                    f"{self.path / name}: {len(committed)} committed parts, manifest "
                    f"says {manifest.segments}"
                )
            try:
                table = read_table(self.path, name, parts=committed) if committed else None
            except TableError as exc:
                raise RunError(str(exc)) from exc
            out[name] = table
        steps = 0 if out["experiences"] is None else out["experiences"].num_rows
        if steps != manifest.steps_committed:
            raise RunError(
                f"{self.path / 'experiences'}: {steps} rows, manifest says "
                f"{manifest.steps_committed}"
            )
        if manifest.segments and not self.checkpoint_path(manifest.segments - 1).exists():
            raise RunError(f"{self.checkpoint_path(manifest.segments - 1)}: missing checkpoint")
        return out

    def remove_orphans(self, manifest: Manifest) -> list[Path]:
        """Delete what an interrupted commit left past the manifest's last segment."""
        removed = []
        folders = [self.path / name for name in RAW_TABLES] + [self.path / "checkpoints", self.path]
        for folder in folders:
            if not folder.is_dir():
                continue
            for path in folder.iterdir():
                match = _INDEXED.match(path.name)
                stale_tmp = path.name.startswith(".") and path.name.endswith(".tmp")
                if stale_tmp or (match and int(match.group(1)) >= manifest.segments):
                    path.unlink()
                    removed.append(path)
        return removed

    def read_checkpoint(self, segment: int) -> dict[str, Any]:
        path = self.checkpoint_path(segment)
        try:
            return json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise RunError(f"{path}: unreadable checkpoint ({exc})") from exc


def state_to_json(state: dict[str, Any]) -> dict[str, Any]:
    """World.get_state() as JSON-able values (floats round-trip exactly through repr)."""
    out = {}
    for key, value in state.items():
        out[key] = value.tolist() if isinstance(value, np.ndarray) else value
    return out
