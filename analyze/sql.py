"""DuckDB over every run: one view per table (design §4, docs/data.md).

`data/atg.duckdb` holds only views, no data: each is `read_parquet` over the parts of one table in
every run, so new runs show up without copying anything. Paths in the views are stored as given:
the default relative `data/runs` is resolved by DuckDB against the working directory, so the
database works when opened from the repository root (`duckdb data/atg.duckdb`) and survives the
repository being moved or cloned; pass an absolute `runs_root` for a database used from anywhere.

The database file is opened only for the duration of one call, so several runs can refresh it one
after another; a call that finds it locked by another process waits briefly and retries.
"""

from __future__ import annotations

import argparse
import glob
import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import duckdb
import pyarrow as pa

from atglab.errors import AtgError, cli_main
from atglab.schemas import TABLES

DEFAULT_DB = Path("data/atg.duckdb")
DEFAULT_RUNS = Path("data/runs")
MAX_CELL = 48  # characters shown of one cell
MAX_LIST = 6  # list items shown of one cell
_LOCK_RETRIES = 50
_LOCK_WAIT = 0.2  # s between attempts: a refresh takes milliseconds, so this is ample


def table_glob(runs_root: Path, table: str) -> str:
    """Every part of `table` in every run; `**` also reaches parts in nested folders."""
    return f"{Path(runs_root).as_posix()}/*/{table}/**/*.parquet"


def refresh_views(db_path: Path = DEFAULT_DB, runs_root: Path = DEFAULT_RUNS) -> list[str]:
    """Create or replace one view per table that has at least one part; return their names.

    A view over no files fails when queried, so tables without parts get no view (and lose a
    stale one from an earlier refresh).
    """
    db_path = Path(db_path)
    db_path.parent.mkdir(parents=True, exist_ok=True)
    created = []
    with _connect(db_path, read_only=False) as con:
        for table in TABLES:
            pattern = table_glob(runs_root, table)
            if glob.glob(pattern, recursive=True):
                con.execute(
                    f"CREATE OR REPLACE VIEW {_ident(table)} AS SELECT * FROM read_parquet("
                    f"{_literal(pattern)}, union_by_name = true, hive_partitioning = false)"
                )
                created.append(table)
            else:
                con.execute(f"DROP VIEW IF EXISTS {_ident(table)}")
        if _refresh_runs_view(con, runs_root):
            created.append("runs")
    return created


# One row per run from its manifest: the object (and the run's identity) as columns, so any table
# joins it `USING (run_id)` to work per object. Read as JSON text, so manifests written before the
# catalogue (no object recorded: the ARcube) or with other extras never break the view.
_RUNS_SQL = """
CREATE OR REPLACE VIEW runs AS
SELECT coalesce(json_extract_string(content, '$.run_id'), '') AS run_id,
       coalesce(json_extract_string(content, '$.config.world.object'), 'ARcube') AS object,
       CAST(json_extract(content, '$.seed') AS BIGINT) AS seed,
       json_extract_string(content, '$.policy') AS policy,
       json_extract_string(content, '$.reward') AS reward,
       CAST(json_extract(content, '$.steps') AS BIGINT) AS steps,
       CAST(json_extract(content, '$.steps_committed') AS BIGINT) AS steps_committed,
       json_extract_string(content, '$.status') AS status
FROM read_text({pattern})
"""


def _refresh_runs_view(con: duckdb.DuckDBPyConnection, runs_root: Path) -> bool:
    pattern = f"{Path(runs_root).as_posix()}/*/manifest.json"
    if not glob.glob(pattern):
        con.execute("DROP VIEW IF EXISTS runs")
        return False
    con.execute(_RUNS_SQL.format(pattern=_literal(pattern)))
    return True


def query(sql: str, db_path: Path = DEFAULT_DB) -> pa.Table:
    """The result of `sql` against the database (read-only), as an Arrow table."""
    db_path = Path(db_path)
    if not db_path.exists():
        raise FileNotFoundError(f"{db_path}: no database; refresh_views() creates it")
    with _connect(db_path, read_only=True) as con:
        relation = con.sql(sql)
        # Statements without a result (SET, COPY ... TO) return None.
        return relation.to_arrow_table() if relation is not None else pa.table({})


def format_table(table: pa.Table, max_rows: int = 50) -> str:
    """A Markdown table, columns padded to line up, with at most `max_rows` rows."""
    if table.num_columns == 0:
        return "(no result)"
    shown = table.slice(0, max_rows)
    header = [_escape(name) for name in table.column_names]
    body = [[_cell(v) for v in row.values()] for row in shown.to_pylist(maps_as_pydicts="strict")]
    numeric = [_is_numeric(f.type) for f in table.schema]
    widths = [max([len(h), 3, *(len(r[i]) for r in body)]) for i, h in enumerate(header)]
    lines = [_row(header, widths, numeric)]
    lines.append(
        _row(
            ["-" * (w - 1) + (":" if n else "-") for w, n in zip(widths, numeric, strict=True)],
            widths,
            numeric,
        )
    )
    lines += [_row(r, widths, numeric) for r in body]
    if table.num_rows > max_rows:
        lines.append(f"\n({max_rows} of {table.num_rows} rows shown)")
    else:
        lines.append(f"\n({table.num_rows} row{'' if table.num_rows == 1 else 's'})")
    return "\n".join(lines)


def add_command(subparsers: argparse._SubParsersAction) -> None:
    """Register `sql` with the `python -m analyze` parser."""
    parser = subparsers.add_parser(
        "sql",
        help="run SQL over every run's tables",
        description="Refresh the views of the DuckDB database, then print the result of SQL.",
    )
    parser.add_argument("sql", help='e.g. "SELECT run_id, count(*) FROM experiences GROUP BY 1"')
    parser.add_argument("--db", type=Path, default=DEFAULT_DB, help="database file")
    parser.add_argument("--runs", type=Path, default=DEFAULT_RUNS, help="folder of run folders")
    parser.add_argument("--max-rows", type=int, default=50, help="rows to print at most")
    parser.set_defaults(run=_run_command)


def _run_command(args: argparse.Namespace) -> int:
    return cli_main("analyze sql", lambda _: _sql_command(args))


def _sql_command(args: argparse.Namespace) -> int:
    try:
        refresh_views(args.db, args.runs)
        result = query(args.sql, args.db)
    except duckdb.Error as exc:
        # DuckDB messages span several lines (the SQL with a caret); the first says what failed.
        raise AtgError(str(exc).strip().splitlines()[0]) from exc
    print(format_table(result, args.max_rows))
    return 0


@contextmanager
def _connect(db_path: Path, read_only: bool) -> Iterator[duckdb.DuckDBPyConnection]:
    con = _retry_on_lock(lambda: duckdb.connect(str(db_path), read_only=read_only))
    try:
        yield con
    finally:
        con.close()


def _retry_on_lock(
    open_db: Callable[[], duckdb.DuckDBPyConnection],
) -> duckdb.DuckDBPyConnection:
    # Another process refreshing the views holds the file's write lock for a moment.
    for attempt in range(_LOCK_RETRIES):
        try:
            return open_db()
        except duckdb.IOException as exc:
            if "lock" not in str(exc).lower() or attempt + 1 == _LOCK_RETRIES:
                raise
            time.sleep(_LOCK_WAIT)
    raise AssertionError("unreachable")


def _ident(name: str) -> str:
    # Quoted, because some table names are SQL keywords (`values`).
    return '"' + name.replace('"', '""') + '"'


def _literal(text: str) -> str:
    return "'" + text.replace("'", "''") + "'"


def _is_numeric(type_: pa.DataType) -> bool:
    return pa.types.is_integer(type_) or pa.types.is_floating(type_) or pa.types.is_decimal(type_)


def _row(cells: list[str], widths: list[int], numeric: list[bool]) -> str:
    padded = [
        c.rjust(w) if n else c.ljust(w) for c, w, n in zip(cells, widths, numeric, strict=True)
    ]
    return "| " + " | ".join(padded) + " |"


def _cell(value: object) -> str:
    return _escape(_clip(_text(value)))


def _text(value: object) -> str:
    if value is None:
        return "NULL"
    if isinstance(value, bytes):
        return f"<{len(value)} bytes>"  # PNG frames: the size says more than the bytes
    if isinstance(value, float):
        return "NaN" if math.isnan(value) else f"{value:.6g}"
    if isinstance(value, list):
        items = [_text(v) for v in value[:MAX_LIST]]
        return "[" + ", ".join(items) + (", …" if len(value) > MAX_LIST else "") + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_text(v)}" for k, v in value.items()) + "}"
    return str(value)


def _clip(text: str) -> str:
    text = " ".join(text.split())  # one line per row
    return text if len(text) <= MAX_CELL else text[: MAX_CELL - 1] + "…"


def _escape(text: str) -> str:
    return text.replace("|", "\\|")
