"""Atomic Parquet parts: a table is a folder of `part-NNNNN.parquet` files (design §4).

A part is written under a hidden temporary name in the same folder, fsynced, then renamed into
place, so a killed writer leaves only whole parts. Reading checks every part against the schema.
"""

from __future__ import annotations

import os
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from atglab.errors import AtgError
from atglab.schemas import SCHEMA_VERSION, TABLES


class TableError(AtgError, ValueError):
    """A table on disk is missing, corrupt or does not match its schema."""


def part_path(run_dir: Path, table: str, index: int) -> Path:
    return Path(run_dir) / table / f"part-{index:05d}.parquet"


def file_metadata(code_version: str, extra: dict[str, str] | None = None) -> dict[str, str]:
    meta = {"schema_version": SCHEMA_VERSION, "code_version": code_version}
    if extra:
        meta.update(extra)
    return meta


def write_part(
    run_dir: Path,
    table: str,
    index: int,
    data: pa.Table | dict,
    metadata: dict[str, str] | None = None,
    schema: pa.Schema | None = None,
) -> Path:
    """Write one part of `table` atomically and return its final path.

    `schema` defaults to the contract's schema for `table` (atglab.schemas.TABLES).
    """
    schema = schema or TABLES[table]
    if isinstance(data, dict):
        data = pa.Table.from_pydict(data, schema=schema)
    else:
        data = data.select(schema.names).cast(schema)
    if metadata:
        data = data.replace_schema_metadata({k.encode(): v.encode() for k, v in metadata.items()})
    final = part_path(run_dir, table, index)
    final.parent.mkdir(parents=True, exist_ok=True)
    sink = pa.BufferOutputStream()
    pq.write_table(data, sink)
    write_bytes_atomic(final, sink.getvalue().to_pybytes())
    return final


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Write `data` to `path` via a hidden temporary name in the same folder, fsynced, renamed.

    A killed writer leaves either the old file or the new one, never a torn one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.tmp"
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def list_parts(run_dir: Path, table: str) -> list[Path]:
    return sorted((Path(run_dir) / table).glob("part-*.parquet"))


def read_table(
    run_dir: Path, table: str, parts: list[Path] | None = None, schema: pa.Schema | None = None
) -> pa.Table:
    """All parts of `table` under `run_dir` (or just `parts`), concatenated, schema-checked."""
    parts = list_parts(run_dir, table) if parts is None else parts
    if not parts:
        raise TableError(f"{Path(run_dir) / table}: table '{table}' has no parts")
    schema = schema or TABLES[table]
    pieces = []
    for path in parts:
        try:
            piece = pq.read_table(path)
        except Exception as exc:  # pyarrow raises several types for damaged files
            raise TableError(f"{path}: not a readable Parquet part ({exc})") from exc
        missing = [n for n in schema.names if n not in piece.column_names]
        if missing:
            raise TableError(f"{path}: missing column '{missing[0]}' of table '{table}'")
        for field in schema:
            got = piece.schema.field(field.name).type
            if got != field.type:
                raise TableError(
                    f"{path}: column '{field.name}' has type {got}, expected {field.type}"
                )
        pieces.append(piece.select(schema.names).replace_schema_metadata(None))
    return pa.concat_tables(pieces)
