"""Property-based fuzzing of every input a user hands the pipeline: configs, manifests, Parquet
parts, catalogue files and SQL text.

Each generated case must end in its documented outcome: accepted, or refused with the module's one
line error (ConfigError, ManifestError, TableError, CatalogueError, SqlRefused, AtgError: what
`cli_main` prints as `PROG: error: ...` with exit code 2), never another exception (a traceback),
never a hang (a per-case time limit), and never a change to any run on disk. Cases are drawn
deterministically (`derandomize=True`), so a failure reproduces. The slow test runs over 5,000
cases; the default suite runs a small sample of each.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import duckdb
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from analyze.sql import SqlRefused, SqlTimeout, check_read_only, query
from atglab.config_io import ConfigError, to_dict
from atglab.errors import AtgError, one_line
from atglab.manifest import Manifest, ManifestError
from atglab.objects import CATALOGUE, CatalogueError, parse_catalogue
from atglab.parts import TableError, check_part, committed_parts, read_part, write_part
from atglab.schemas import TABLES
from atglab.views import refresh_views
from collect.checks import load_config
from collect.settings import CollectConfig

CASE_SECONDS = 10  # a case that takes longer is a hang
# Cases per input kind in the slow test (5,250 in all) and in the default sample.
SLOW = {"config": 1500, "config_text": 500, "manifest": 1500, "part": 750, "catalogue": 750}
SLOW_SQL = 250  # the dearest cases: each opens the database
SAMPLE = 40


@contextlib.contextmanager
def _time_limit(seconds: int = CASE_SECONDS) -> Iterator[None]:
    def hang(signum, frame):
        raise AssertionError(f"a case ran longer than {seconds} s (a hang)")

    previous = signal.signal(signal.SIGALRM, hang)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _settings(examples: int) -> settings:
    return settings(
        max_examples=examples,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )


def _digest(folder: Path) -> dict[str, str]:
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


# ---------------------------------------------------------------- values and TOML text

_SCALARS = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([0, 1, -1, 2**31, 2**40, 2**63, -(2**63), 10**30]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 5e-324, 1e-300, 1e300, 1e-9, 1e6, 0.5, 100000000.0]),
    st.booleans(),
    st.text(max_size=12),
)
_VALUES = st.recursive(_SCALARS, lambda inner: st.lists(inner, max_size=4), max_leaves=8)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string for these characters
    return "[" + ", ".join(_toml_value(v) for v in value) + "]"


def _toml(tables: dict[str, dict[str, Any]]) -> str:
    lines = [f"{k} = {_toml_value(v)}" for k, v in tables.get("", {}).items()]
    for table, keys in tables.items():
        if table:
            lines.append(f"[{table}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in keys.items()]
    return "\n".join(lines) + "\n"


def _leaves(data: dict[str, Any], where: str = "") -> Iterator[tuple[str, str]]:
    for key, value in data.items():
        if isinstance(value, dict):
            yield from _leaves(value, f"{where}.{key}" if where else key)
        else:
            yield where, key


_CONFIG_LEAVES = sorted(_leaves(to_dict(CollectConfig())))


@st.composite
def configs(draw) -> str:
    """A config file: some real fields of CollectConfig (and an unknown one now and then) set
    to arbitrary values, near-miss values and nested lists."""
    picks = draw(st.lists(st.sampled_from(_CONFIG_LEAVES), min_size=1, max_size=4, unique=True))
    tables: dict[str, dict[str, Any]] = {}
    for table, key in picks:
        tables.setdefault(table, {})[key] = draw(_VALUES)
    if draw(st.booleans()):
        table = draw(st.sampled_from(sorted({t for t, _ in _CONFIG_LEAVES})))
        tables.setdefault(table, {})[draw(st.from_regex(r"[a-z_]{1,10}", fullmatch=True))] = 1
    return _toml(tables)


def _config_case(tmp_path: Path, text: str | bytes) -> None:
    path = tmp_path / "case.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8", "surrogatepass"))
    with _time_limit():
        try:
            load_config(path)
        except ConfigError as exc:
            assert one_line(exc).startswith(str(path))  # the line names the file


# ---------------------------------------------------------------- manifests


def _real_manifest() -> dict[str, Any]:
    manifest = Manifest(
        run_id="r1",
        seed=5,
        policy="imsl",
        reward="meanvar",
        actions=["ORBIT", "GRASP"],
        steps=6,
        commit_every=2,
        recording=False,
        config=to_dict(CollectConfig()),
        code_version="0.1.0+test",
        schema_version="1",
        mujoco_version="4.1.0",
        status="interrupted",
        steps_committed=4,
        segments=2,
    )
    return json.loads(manifest.to_json())


_JSON = st.recursive(
    st.one_of(
        st.none(),
        st.booleans(),
        st.integers(min_value=-(2**80), max_value=2**80),
        st.floats(allow_nan=False, allow_infinity=False),
        st.text(max_size=10),
    ),
    lambda inner: st.one_of(
        st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=6,
)


@st.composite
def manifests(draw) -> bytes:
    data = _real_manifest()
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["drop", "set", "add", "raw"]))
        key = draw(st.sampled_from(sorted(data) or ["run_id"]))
        if kind == "drop":
            data.pop(key, None)
        elif kind == "set":
            data[key] = draw(_JSON)
        elif kind == "add":
            data[draw(st.text(max_size=8))] = draw(_JSON)
        else:
            return draw(st.binary(max_size=200))
    text = json.dumps(data)
    if draw(st.booleans()):  # a 5000-digit integer is valid JSON but no Python int conversion
        text = text.replace('"seed": 5', '"seed": ' + "9" * draw(st.integers(10, 5000)), 1)
    return text.encode()


def _manifest_case(run: Path, data: bytes) -> None:
    path = run / "manifest.json"
    path.write_bytes(data)
    with _time_limit():
        try:
            Manifest.from_json(data.decode("utf-8", "replace"), path)
        except ManifestError as exc:
            assert one_line(exc).startswith(str(path))
        try:
            committed_parts(run, "experiences")
        except TableError as exc:
            assert str(run) in one_line(exc)


# ---------------------------------------------------------------- Parquet parts


def _experiences(n: int) -> pa.Table:
    return pa.Table.from_pydict(
        {
            "run_id": ["r1"] * n,
            "step": list(range(n)),
            "action": ["ORBIT"] * n,
            "rho": [[0.5 * i] for i in range(n)],
            "aspect_before": [f"a{i}" for i in range(n)],
            "aspect_after": [f"a{i + 1}" for i in range(n)],
            "selection": ["coverage"] * n,
            "reward": [1.0] * n,
            "value": [0.25] * n,
            "sim_time_start": [float(i) for i in range(n)],
            "sim_time_end": [i + 1.0 for i in range(n)],
            "converged": [False] * n,
            "centre": [[1.0, 0.0, 0.145]] * n,
        },
        schema=TABLES["experiences"],
    )


@st.composite
def damaged_parts(draw, good: bytes) -> bytes:
    data = bytearray(good)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["flip", "truncate", "insert", "zero"]))
        at = draw(st.integers(0, max(len(data) - 1, 0)))
        if kind == "flip" and data:
            data[at] ^= 1 << draw(st.integers(0, 7))
        elif kind == "truncate":
            del data[at:]
        elif kind == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=16))
        elif data:
            end = min(len(data), at + draw(st.integers(1, 64)))
            data[at:end] = bytes(end - at)
    return bytes(data)


def _part_case(part: Path, data: bytes) -> None:
    part.write_bytes(data)
    with _time_limit():
        for check in (check_part, read_part):
            try:
                check(part, "experiences")
            except TableError as exc:
                assert one_line(exc).startswith(str(part))


# ---------------------------------------------------------------- catalogue files


@st.composite
def catalogues(draw) -> str:
    text = CATALOGUE.read_text(encoding="utf-8")
    lines = text.splitlines()
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["drop", "replace", "value"]))
        at = draw(st.integers(0, len(lines) - 1))
        if kind == "drop":
            del lines[at]
        elif kind == "replace":
            lines[at] = draw(st.text(max_size=30))
        elif "=" in lines[at]:
            key = lines[at].split("=", 1)[0]
            lines[at] = f"{key}= {_toml_value(draw(_VALUES))}"
        if not lines:
            lines = [""]
    return "\n".join(lines)


def _catalogue_case(text: str) -> None:
    with _time_limit():
        try:
            parse_catalogue(text, "case.toml")
        except CatalogueError as exc:
            assert "case.toml" in one_line(exc)


# ---------------------------------------------------------------- SQL text

_FRAGMENTS = st.sampled_from(
    [
        "SELECT",
        "*",
        "FROM",
        "experiences",
        "frames",
        "runs",
        "WHERE",
        "step",
        ">",
        "1",
        ";",
        "count(*)",
        "GROUP BY 1",
        "ORDER BY 1",
        "LIMIT 3",
        "WITH t AS (SELECT 1)",
        "UNION ALL",
        "read_parquet('/etc/passwd')",
        "read_blob('/etc/hostname')",
        "COPY",
        "TO '/tmp/x'",
        "ATTACH ':memory:' AS m",
        "INSTALL httpfs",
        "SET threads = 1",
        "PRAGMA version",
        "CREATE TABLE z AS",
        "DROP VIEW experiences",
        "--",
        "/*",
        "*/",
        "'",
        '"',
        "(",
        ")",
        "EXPLAIN",
        "ANALYZE",
        "DESCRIBE",
        "SHOW TABLES",
        "SUMMARIZE experiences",
        "VALUES (1)",
        "CROSS JOIN",
        "range(1000000)",
        "glob('/*')",
        "getenv('HOME')",
        "CALL",
        "checkpoint",
    ]
)
_SQL = st.one_of(
    st.lists(_FRAGMENTS, min_size=1, max_size=10).map(" ".join),
    st.text(max_size=60),
)


def _sql_case(db: Path, sql: str) -> None:
    with _time_limit():
        try:
            check_read_only(sql)
        except SqlRefused:
            return
        except duckdb.Error:  # does not parse: the CLI says so in one line
            return
        try:
            query(sql, db, timeout=2.0)
        except (AtgError, SqlTimeout, duckdb.Error):
            pass


# ---------------------------------------------------------------- the fixtures and tests


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> dict[str, Any]:
    """A runs folder of two small committed runs and its database; a good part's bytes."""
    root = tmp_path_factory.mktemp("fuzz")
    runs = root / "runs"
    for run_id in ("r1", "r2"):
        run = runs / run_id
        for segment in range(2):
            write_part(run, "experiences", segment, _experiences(3))
        manifest = _real_manifest() | {"run_id": run_id, "steps_committed": 6}
        (run / "manifest.json").write_text(json.dumps(manifest))
    db = root / "atg.duckdb"
    refresh_views(db, runs)
    sink = pa.BufferOutputStream()
    pq.write_table(_experiences(5), sink)
    return {"root": root, "runs": runs, "db": db, "good_part": sink.getvalue().to_pybytes()}


def _run_all(world: dict[str, Any], tmp_path: Path, counts: dict[str, int], sql: int) -> int:
    runs_before = _digest(world["runs"])
    scratch = tmp_path / "scratch"
    (scratch / "experiences").mkdir(parents=True)
    done = {"n": 0}

    def count(fn):
        def wrapped(case):
            fn(case)
            done["n"] += 1

        return wrapped

    given(configs())(_settings(counts["config"])(count(lambda t: _config_case(tmp_path, t))))()
    raw = st.one_of(st.binary(max_size=300), st.text(max_size=300))
    given(raw)(_settings(counts["config_text"])(count(lambda t: _config_case(tmp_path, t))))()
    given(manifests())(_settings(counts["manifest"])(count(lambda d: _manifest_case(scratch, d))))()
    part = scratch / "experiences" / "part-00000.parquet"
    given(damaged_parts(world["good_part"]))(
        _settings(counts["part"])(count(lambda d: _part_case(part, d)))
    )()
    given(catalogues())(_settings(counts["catalogue"])(count(_catalogue_case)))()
    given(_SQL)(_settings(sql)(count(lambda s: _sql_case(world["db"], s))))()
    assert _digest(world["runs"]) == runs_before  # nothing a case did reached a run
    return done["n"]


def test_fuzz_sample(world, tmp_path) -> None:
    n = _run_all(world, tmp_path, dict.fromkeys(SLOW, SAMPLE), SAMPLE)
    assert n == SAMPLE * (len(SLOW) + 1)


@pytest.mark.slow
def test_fuzz_five_thousand_cases(world, tmp_path) -> None:
    n = _run_all(world, tmp_path, SLOW, SLOW_SQL)
    assert n == sum(SLOW.values()) + SLOW_SQL >= 5_000
