"""Power loss at every point of a commit, in the manner of SQLite's crash tests and lazyfs.

A power loss keeps a file's data only once the file was fsynced, and a directory entry (create,
rename, mkdir, unlink, rmdir) only once its folder was fsynced. Every durable write of the
collector, the sweep and the DuckDB views goes through `atglab.durable`; `Shim` replaces its
primitives while a real run commits and records the operations in order. `Disk` replays them
over the tree as it was (all durable) and, at each crash point (each prefix of the sequence),
builds the trees a power loss may leave, the kernel free to reorder what is not yet durable:
every pending directory change lost; each one alone reached the disk; all of them reached it;
all but one; and (the slow set) each in-order prefix of them, and a SIGKILL (everything the
process did, nothing lost). File data is what was last fsynced (a file DuckDB or Rerun writes is
seen at its fsync; one renamed without an fsync holds nothing).

Each tree is checked twice. Against the promises: a file that `replace_file`/`commit_file` had
finished is there with its bytes (or with what a later write put in its place), and once the
traced call returned, nothing it did can be lost. Through the readers, on real files: the
committed segments (the manifest's `segments`) read back through atglab.parts.read_table and
the DuckDB views equal to those of the uninterrupted run, nothing past them visible, and
`collect_run(resume=True)` finishing a run equal to the uninterrupted one, file for file. The
same for the sweep's results parts and for data/atg.duckdb.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import re
import shutil
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import duckdb
import pyarrow as pa
import pytest

from analyze.sql import query
from atglab import durable
from atglab.parts import RAW_TABLES, TableError, part_path, read_part, read_table
from atglab.views import add_views, refresh_views
from collect.collector import RunRequest, collect_run
from collect.logbook import RunError
from collect.settings import CollectConfig

STEPS, COMMIT_EVERY = 12, 4
ABSENT = b"\0absent"  # a promise that a path is gone
UNKNOWN = b"\0unknown"  # the data of a file another library wrote and nobody fsynced


# ----------------------------------------------------------------------- recording the writes
@dataclass(frozen=True)
class Op:
    kind: str  # create truncate write fsync fsync_dir rename mkdir unlink rmdir done
    path: Path
    to: Path | None = None
    data: bytes | None = None


class Shim:
    """Records every call of atglab.durable's primitives (in the order they happened, across
    threads) and a `done` mark with the file's bytes when `replace_file`/`commit_file` return."""

    def __init__(self) -> None:
        self.ops: list[Op] = []
        self._lock = threading.RLock()
        self._real = {
            name: getattr(durable, name)
            for name in (
                "write_file",
                "fsync_file",
                "fsync_dir",
                "rename",
                "mkdir_one",
                "unlink",
                "rmdir",
                "replace_file",
                "commit_file",
            )
        }

    @contextlib.contextmanager
    def installed(self) -> Iterator[Shim]:
        with pytest.MonkeyPatch.context() as mp:
            for name in self._real:
                mp.setattr(durable, name, getattr(self, name))
            yield self

    def _record(self, *ops: Op) -> None:
        self.ops.extend(ops)

    def write_file(self, path, data) -> None:
        with self._lock:
            existed = Path(path).exists()
            self._real["write_file"](path, data)
            kind = "truncate" if existed else "create"
            self._record(Op(kind, Path(path)), Op("write", Path(path), data=bytes(data)))
            self._record(Op("fsync", Path(path)))

    def fsync_file(self, path) -> None:
        with self._lock:
            self._real["fsync_file"](path)
            self._record(Op("fsync", Path(path), data=Path(path).read_bytes()))

    def fsync_dir(self, path) -> None:
        with self._lock:
            self._real["fsync_dir"](path)
            self._record(Op("fsync_dir", Path(path)))

    def rename(self, src, dst) -> None:
        with self._lock:
            self._real["rename"](src, dst)
            self._record(Op("rename", Path(src), Path(dst)))

    def mkdir_one(self, path) -> None:
        with self._lock:
            self._real["mkdir_one"](path)
            self._record(Op("mkdir", Path(path)))

    def unlink(self, path) -> None:
        with self._lock:
            self._real["unlink"](path)
            self._record(Op("unlink", Path(path)))

    def rmdir(self, path) -> None:
        with self._lock:
            self._real["rmdir"](path)
            self._record(Op("rmdir", Path(path)))

    def replace_file(self, path, data) -> None:
        self._real["replace_file"](path, data)
        with self._lock:
            self._record(Op("done", Path(path), data=bytes(data)))

    def commit_file(self, tmp, path) -> None:
        self._real["commit_file"](tmp, path)
        with self._lock:
            self._record(Op("done", Path(path), data=Path(path).read_bytes()))


# ----------------------------------------------------------------------- the disk model
@dataclass(eq=False)
class Node:
    """A file (data: what the process wrote; synced: what an fsync made durable) or a folder
    (entries: what the process sees; durable: as of its last fsync; pending: changes since)."""

    data: bytes | None = None  # None: a folder
    synced: bytes = b""
    entries: dict[str, Node] = field(default_factory=dict)
    durable: dict[str, Node] = field(default_factory=dict)
    pending: list[Change] = field(default_factory=list)


@dataclass(frozen=True, eq=False)
class Change:
    """One directory-entry change in `folder`: `name` now names `node` (None: removed); a
    rename also removes `old`."""

    seq: int
    folder: Node
    name: str
    node: Node | None
    old: str | None = None

    def apply(self, entries: dict[str, Node]) -> None:
        if self.old is not None and entries.get(self.old) is self.node:
            del entries[self.old]
        if self.node is None:
            entries.pop(self.name, None)
        else:
            entries[self.name] = self.node

    def describe(self) -> str:
        if self.node is None:
            return f"rm {self.name}"
        return f"mv {self.old} {self.name}" if self.old else f"add {self.name}"


Tree = dict[str, bytes | None]  # relative path -> file data, or None for a folder


class Disk:
    """The tree under `root` as a power loss sees it, advanced op by op."""

    def __init__(self, root: Path) -> None:
        self.root_path = Path(root)
        self.root = self._load(self.root_path)
        self._seq = 0

    def copy(self) -> Disk:
        """Another model of the same tree, all durable (before any op)."""

        def copy(node: Node) -> Node:
            if node.data is not None:
                return Node(data=node.data, synced=node.synced)
            out = Node()
            out.entries = {name: copy(child) for name, child in node.entries.items()}
            out.durable = dict(out.entries)
            return out

        other = object.__new__(Disk)
        other.root_path, other.root, other._seq = self.root_path, copy(self.root), 0
        return other

    def _load(self, path: Path) -> Node:
        if path.is_dir():
            node = Node()
            for child in sorted(path.iterdir()):
                node.entries[child.name] = self._load(child)
            node.durable = dict(node.entries)
            return node
        data = path.read_bytes()
        return Node(data=data, synced=data)

    def _parent(self, path: Path) -> tuple[Node, str]:
        rel = path.relative_to(self.root_path)  # an op outside the root is a harness error
        node = self.root
        for part in rel.parts[:-1]:
            node = node.entries[part]
        return node, rel.parts[-1]

    def _lookup(self, path: Path) -> Node | None:
        if path == self.root_path:
            return self.root
        folder, name = self._parent(path)
        return folder.entries.get(name)

    def _change(self, folder: Node, name: str, node: Node | None, old: str | None = None):
        self._seq += 1
        change = Change(self._seq, folder, name, node, old)
        change.apply(folder.entries)
        folder.pending.append(change)

    def apply(self, op: Op) -> bytes | None:
        """Advance by one op; a rename returns the data it puts under its new name."""
        if op.kind == "done":
            return None
        if op.kind in ("create", "mkdir"):
            folder, name = self._parent(op.path)
            self._change(folder, name, Node(data=b"") if op.kind == "create" else Node())
        elif op.kind == "truncate":
            node = self._lookup(op.path)
            assert node is not None
            node.data = b""
        elif op.kind == "write":
            node = self._lookup(op.path)
            assert node is not None
            node.data = op.data
        elif op.kind == "fsync":
            node = self._lookup(op.path)
            if node is None:  # written by another library: first seen here
                folder, name = self._parent(op.path)
                node = Node(data=b"")
                self._change(folder, name, node)
            if op.data is not None:
                node.data = op.data
            assert node.data is not None and node.data != UNKNOWN
            node.synced = node.data
        elif op.kind == "fsync_dir":
            node = self._lookup(op.path)
            assert node is not None and node.data is None
            node.durable = dict(node.entries)
            node.pending = []
        elif op.kind == "rename":
            assert op.to is not None and op.to.parent == op.path.parent  # one folder
            folder, old = self._parent(op.path)
            node = folder.entries.get(old)
            if node is None:  # written by another library, never fsynced
                node = Node(data=UNKNOWN)
            self._change(folder, op.to.name, node, old)
            return node.data
        elif op.kind in ("unlink", "rmdir"):
            folder, name = self._parent(op.path)
            self._change(folder, name, None)
        else:
            raise AssertionError(op.kind)
        return None

    # -- the trees a power loss may leave now
    def _walk(self, entries_of: Callable[[Node], dict[str, Node]], synced: bool) -> Tree:
        tree: Tree = {}

        def walk(node: Node, rel: str) -> None:
            for name, child in sorted(entries_of(node).items()):
                path = f"{rel}/{name}" if rel else name
                if child.data is None:
                    tree[path] = None
                    walk(child, path)
                else:
                    tree[path] = child.synced if synced else child.data

        walk(self.root, "")
        return tree

    def _pending(self) -> list[Change]:
        found: list[Change] = []

        def walk(node: Node, seen: set[int]) -> None:
            if id(node) in seen or node.data is not None:
                return
            seen.add(id(node))
            found.extend(node.pending)
            for child in [*node.entries.values(), *node.durable.values()]:
                walk(child, seen)
            for change in node.pending:
                if change.node is not None:
                    walk(change.node, seen)

        walk(self.root, set())
        return sorted(found, key=lambda c: c.seq)

    def crash_trees(self, full: bool) -> Iterator[tuple[str, Tree]]:
        """(variant, tree) for every state a power loss now may leave (see the module doc)."""
        pending = self._pending()

        def with_changes(changes: list[Change]) -> Callable[[Node], dict[str, Node]]:
            def entries_of(node: Node) -> dict[str, Node]:
                entries = dict(node.durable)
                for change in changes:
                    if change.folder is node:
                        change.apply(entries)
                return entries

            return entries_of

        yield "lost", self._walk(with_changes([]), synced=True)
        for change in pending:
            yield f"alone {change.describe()}", self._walk(with_changes([change]), synced=True)
        if len(pending) > 1:
            yield "all entries", self._walk(lambda n: n.entries, synced=True)
            for change in pending:
                others = [c for c in pending if c is not change]
                yield f"all but {change.describe()}", self._walk(with_changes(others), synced=True)
        if full:
            for j in range(2, len(pending)):
                yield f"first {j}", self._walk(with_changes(pending[:j]), synced=True)
            yield "sigkill", self._walk(lambda n: n.entries, synced=False)

    def volatile(self) -> Tree:
        return self._walk(lambda n: n.entries, synced=False)


def real_tree(root: Path) -> Tree:
    tree: Tree = {}
    for path in sorted(Path(root).rglob("*")):
        rel = path.relative_to(root).as_posix()
        tree[rel] = None if path.is_dir() else path.read_bytes()
    return tree


def materialize(tree: Tree, root: Path) -> None:
    """Lay `tree` out at `root` (whatever was there goes)."""
    shutil.rmtree(root, ignore_errors=True)
    root.mkdir(parents=True)
    for rel, data in sorted(tree.items()):
        path = root / rel
        if data is None:
            path.mkdir()
        else:
            path.write_bytes(data)


def signature(tree: Tree) -> str:
    h = hashlib.sha256()
    for rel, data in sorted(tree.items()):
        h.update(rel.encode() + b"\0" + (b"/" if data is None else hashlib.sha256(data).digest()))
    return h.hexdigest()


# ----------------------------------------------------------------------- crash points
@dataclass
class CrashState:
    tree: Tree
    points: list[tuple[int, str]]  # (crash point, variant) that leave this tree


@dataclass
class Exploration:
    points: int  # crash points: 0 .. len(ops)
    states: int  # (point, variant) pairs checked against the promises
    trees: dict[str, CrashState]  # distinct trees, by signature
    broken: list[tuple[str, str]]  # promises broken: (where, what)


def explore(root: Path, baseline: Disk, ops: list[Op], full: bool) -> Exploration:
    """Every crash point of `ops`, every variant: the promises checked, the trees collected."""
    disk = baseline.copy()
    promised: dict[str, set[bytes]] = {}  # path -> what it may hold now (a finished write on)
    trees: dict[str, CrashState] = {}
    broken: list[tuple[str, str]] = []
    states = 0
    for point in range(len(ops) + 1):
        if point:
            op = ops[point - 1]
            renamed = disk.apply(op)
            rel = op.path.relative_to(root).as_posix()
            if op.kind == "done":
                assert op.data is not None
                promised[rel] = {op.data}
            elif op.kind == "rename" and op.to is not None:
                to = op.to.relative_to(root).as_posix()
                if to in promised and renamed is not None:
                    promised[to].add(renamed)
                if rel in promised:
                    promised[rel].add(ABSENT)
            elif op.kind in ("unlink", "rmdir", "create", "truncate") and rel in promised:
                promised[rel].add(ABSENT if op.kind in ("unlink", "rmdir") else b"")
        for variant, tree in disk.crash_trees(full):
            states += 1
            for rel, allowed in promised.items():
                got = tree.get(rel, ABSENT)
                if got not in allowed:
                    shown = "absent" if got == ABSENT else f"{len(got or b'')} bytes"
                    where = f"point {point} ({_op_text(ops, point, root)}), {variant}"
                    what = f"{rel} is {shown}, a finished write left it otherwise"
                    broken.append((where, what))
            if point == len(ops) and _visible(tree) != _visible(disk.volatile()):
                where = f"point {point} (the end: the call returned), {variant}"
                lost = sorted(set(_visible(tree).items()) ^ set(_visible(disk.volatile()).items()))
                broken.append((where, f"not all durable: {lost[0][0]} differs"))
            key = signature(tree)
            trees.setdefault(key, CrashState(tree, [])).points.append((point, variant))
    return Exploration(len(ops) + 1, states, trees, broken)


def _visible(tree: Tree) -> Tree:
    """The tree without hidden temporaries (`.NAME.tmp`: no reader looks at them)."""
    return {rel: data for rel, data in tree.items() if not rel.rsplit("/", 1)[-1].startswith(".")}


def _op_text(ops: list[Op], point: int, root: Path) -> str:
    if not point:
        return "before the first op"
    op = ops[point - 1]
    to = f" -> {op.to.name}" if op.to else ""
    return f"after {op.kind} {op.path.relative_to(root).as_posix()}{to}"


def record(root: Path, action: Callable[[], object]) -> tuple[Disk, list[Op]]:
    """The disk model of `root` as it is now (all durable) and the ops `action` makes; checks
    that the model, replayed, ends as the real tree (so no write went around the shim)."""
    baseline = Disk(root)
    shim = Shim()
    with shim.installed():
        action()
    replayed = baseline.copy()  # a second model, advanced to the end: must equal the real tree
    for op in shim.ops:
        replayed.apply(op)
    want, got = real_tree(root), replayed.volatile()
    assert sorted(got) == sorted(want), "a change went around atglab.durable"
    for rel, data in got.items():
        if data != UNKNOWN:
            assert data == want[rel], f"{rel}: written around atglab.durable"
    return baseline, shim.ops


# ----------------------------------------------------------------------- the collector
def _request(out: Path, **kw) -> RunRequest:
    fields = dict(
        out=out,
        steps=STEPS,
        seed=3,
        policy="imsl",
        actions=("ORBIT",),
        config=CollectConfig(commit_every=COMMIT_EVERY),
        recording=False,
        progress=False,
    )
    return RunRequest(**(fields | kw))


class InlineRecorder:
    """collect.recorder.RecordingWriter without its process: the same `write_segment` call in
    this process, so the shim sees the recording's writes too."""

    def write(self, path: Path, run_id: str, *args, **kwargs) -> None:
        from collect.recording import write_segment

        write_segment(path, run_id, *args, **kwargs)

    def close(self) -> None:
        pass


@dataclass
class CollectTrace:
    root: Path  # the model's root: holds runs/run
    reference: Path  # the uninterrupted run, copied out
    baseline: Disk
    ops: list[Op]
    recording: bool
    steps: int


def _trace_collect(base: Path, recording: bool, steps: int) -> CollectTrace:
    root = base / "disk"
    root.mkdir(parents=True)
    run = root / "runs" / "run"
    request = _request(run, recording=recording, steps=steps)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("collect.collector.RecordingWriter", InlineRecorder)
        baseline, ops = record(root, lambda: collect_run(request))
    reference = base / "reference" / "run"
    shutil.copytree(run, reference)
    return CollectTrace(root, reference, baseline, ops, recording, steps)


@pytest.fixture(scope="module")
def collect_trace(tmp_path_factory) -> CollectTrace:
    return _trace_collect(tmp_path_factory.mktemp("power"), recording=False, steps=STEPS)


@functools.cache
def _reference_prefix(reference: Path, table: str, segments: int) -> pa.Table:
    return pa.concat_tables(
        [read_part(part_path(reference, table, i), table) for i in range(segments)]
    )


def _committed_segments(run: Path) -> int | None:
    """The crashed run's manifest `segments` (None: no manifest); an unreadable one fails."""
    path = run / "manifest.json"
    if not path.exists():
        return None
    return int(json.loads(path.read_text())["segments"])


def check_readers(trace: CollectTrace, root: Path, views: bool) -> int | None:
    """The readers on a crashed tree at `root` (the DuckDB views if `views`): the committed
    segments, as the uninterrupted run has them, and nothing more. Returns the segments (None:
    no manifest)."""
    run = root / "runs" / "run"
    segments = _committed_segments(run)
    k = segments or 0
    for table in RAW_TABLES:
        if k == 0:
            with pytest.raises(TableError, match="no parts"):
                read_table(run, table)
            continue
        assert read_table(run, table).equals(_reference_prefix(trace.reference, table, k)), table
    if k:
        assert (run / "checkpoints" / f"state-{k - 1:05d}.json").read_bytes() == (
            trace.reference / "checkpoints" / f"state-{k - 1:05d}.json"
        ).read_bytes()
    for i in range(k if trace.recording else 0):
        name = f"recording-{i:05d}.rrd"
        assert (run / name).read_bytes() == (trace.reference / name).read_bytes(), name
    if views:
        _check_views(trace, root, k)
    return segments


def _check_views(trace: CollectTrace, root: Path, k: int) -> None:
    """The DuckDB views over the crashed runs folder: the committed rows (two queries: each
    costs DuckDB ~0.2 s to open and sandbox)."""
    warnings: list[str] = []
    db = root / "atg.duckdb"
    refresh_views(db, root / "runs", warn=warnings.append)
    assert warnings == []
    if not k:
        return
    got = query("SELECT * FROM experiences", db)
    assert got.to_pylist() == _reference_prefix(trace.reference, "experiences", k).to_pylist()
    sql = ", ".join(f"(SELECT list(step ORDER BY step) FROM {t}) AS {t}" for t in RAW_TABLES)
    row = query(f"SELECT {sql}, (SELECT list(steps_committed) FROM runs) AS runs", db).to_pylist()
    want = {
        t: sorted(_reference_prefix(trace.reference, t, k)["step"].to_pylist()) for t in RAW_TABLES
    }
    assert row == [want | {"runs": [min(k * COMMIT_EVERY, trace.steps)]}]


def check_resume(trace: CollectTrace, root: Path, segments: int | None) -> None:
    """--resume finishes the crashed run into one equal to the uninterrupted run, file for file
    (one whose first manifest never reached the disk it starts over); a run folder that never
    reached the disk is refused ("nothing to resume") and collected afresh."""
    run = root / "runs" / "run"
    request = _request(run, recording=trace.recording, steps=trace.steps, resume=True)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("collect.collector.RecordingWriter", InlineRecorder)
        if segments is None and not run.is_dir():
            with pytest.raises(RunError, match="nothing to resume"):
                collect_run(request)
            request = _request(run, recording=trace.recording, steps=trace.steps)
        outcome = collect_run(request)
    assert outcome.manifest.status == "complete" and not outcome.interrupted
    for table in RAW_TABLES:
        assert read_table(run, table).equals(read_table(trace.reference, table)), table
    # The same files, no orphan or temporary left; the same bytes (a recording's chunk ids are
    # fresh in every run: the same chunks).
    want, got = real_tree(trace.reference), real_tree(run)
    assert sorted(got) == sorted(want)
    for rel, data in want.items():
        if rel.endswith(".rrd"):
            assert _chunks(run / rel) == _chunks(trace.reference / rel), rel
        else:
            assert got[rel] == data, rel


def _chunks(path: Path) -> list[tuple[str, bool, int]]:
    """A recording's chunks as (entity, static, rows), in order: what a viewer loads from it."""
    import rerun as rr

    return [
        (str(c.entity_path), c.is_static, c.to_record_batch().num_rows)
        for c in rr.chunk.RrdReader(path).stream()
    ]


def _representatives(
    states: dict[str, CrashState], every: bool, kind: Callable[[Tree], object]
) -> set[str]:
    """The trees to run the costly checks on: all of them, or, per kind (what a reader sees:
    the committed segments, the results parts there), the one holding most files (the most
    orphans and temporaries to clear)."""
    if every:
        return set(states)
    best: dict[object, tuple[int, str]] = {}
    for key, state in states.items():
        k = kind(state.tree)
        best[k] = max(best.get(k, (-1, "")), (len(state.tree), key))
    return {key for _, key in best.values()}


def _names_of(tree: Tree) -> object:
    return tree.get("runs/run/manifest.json"), frozenset(_visible(tree))


def _segments_of(tree: Tree) -> object:
    manifest = tree.get("runs/run/manifest.json")
    try:
        return json.loads(manifest)["segments"] if manifest is not None else None
    except ValueError:
        return "unreadable"


def _run_collect_cases(trace: CollectTrace, full: bool) -> Exploration:
    found = explore(trace.root, trace.baseline, trace.ops, full)
    # Fast: one tree per committed-segment count. Full: one per manifest and set of visible
    # names (what --resume acts on: it reads the manifest and the committed parts, and clears
    # orphans and temporaries by name); each time the one with the most temporaries.
    kind = _names_of if full else _segments_of
    resumes = _representatives(found.trees, False, kind)
    failures = list(found.broken)
    for key, state in found.trees.items():
        materialize(state.tree, trace.root)
        try:
            segments = check_readers(trace, trace.root, views=key in resumes)
            if key in resumes:
                check_resume(trace, trace.root, segments)
        except Exception as exc:  # every failure is reported, with the state that caused it
            failures.append(_failure(state, exc))
    print(
        f"\npower loss: {found.points} crash points, {found.states} post-crash states, "
        f"{len(found.trees)} distinct trees, {len(resumes)} resumed"
    )
    assert not failures, _summary(failures)
    return found


def _failure(state: CrashState, exc: Exception) -> tuple[str, str]:
    point, variant = state.points[0]
    text = str(exc).strip()
    line = text.splitlines()[0] if text else ""
    return f"point {point}, {variant}", f"{type(exc).__name__}: {line}"


def _summary(failures: list[tuple[str, str]]) -> str:
    """One line per kind of failure, at its first crash point, with how often it occurred."""
    kinds: dict[str, tuple[str, int]] = {}
    for where, what in failures:
        kind = re.sub(r"\d+", "N", what)
        first, n = kinds.get(kind, (f"{where}: {what}", 0))
        kinds[kind] = (first, n + 1)
    shown = [f"{n} x {first}" for first, n in kinds.values()]
    return f"{len(failures)} failures of {len(kinds)} kinds:\n" + "\n".join(shown[:30])


def test_a_power_loss_at_any_point_of_a_collect_keeps_every_commit(collect_trace):
    """12 actions, a commit every 4: the fresh manifest, 3 segments of 4 parts, a checkpoint and
    a manifest each, the status changes; a crash after every one of their ops."""
    found = _run_collect_cases(collect_trace, full=False)
    assert found.points > 100 and len(found.trees) > 50


@pytest.mark.slow
def test_a_power_loss_at_any_point_of_a_collect_every_state_resumed(collect_trace):
    found = _run_collect_cases(collect_trace, full=True)
    assert found.states > found.points


@pytest.mark.slow
def test_a_power_loss_during_a_resume_keeps_every_commit(collect_trace, tmp_path):
    """A resume of a crashed run (orphans and temporaries to clear, two segments to commit),
    itself crashed at every point."""
    found = explore(collect_trace.root, collect_trace.baseline, collect_trace.ops, full=False)
    mid = [(len(s.tree), key) for key, s in found.trees.items() if _segments_of(s.tree) == 1]
    crashed = found.trees[max(mid)[1]].tree
    root = tmp_path / "disk"
    materialize(crashed, root)
    request = _request(root / "runs" / "run", resume=True)
    baseline, ops = record(root, lambda: collect_run(request))
    assert [op for op in ops if op.kind == "unlink"], "the crashed run left nothing to clear"
    trace = CollectTrace(root, collect_trace.reference, baseline, ops, False, STEPS)
    _run_collect_cases(trace, full=False)


@pytest.mark.slow
def test_a_power_loss_keeps_the_recordings_of_every_commit(tmp_path):
    """With recordings (written in this process, so the shim sees them): each committed
    segment's .rrd is there, whole, after any crash."""
    trace = _trace_collect(tmp_path, recording=True, steps=8)
    assert any(op.path.name.startswith(".recording-") for op in trace.ops)
    _run_collect_cases(trace, full=False)


# ----------------------------------------------------------------------- data/atg.duckdb
@dataclass
class ViewsCase:
    root: Path
    db: Path
    baseline: Disk
    ops: list[Op]
    old: dict[str, object]  # what the database showed before the traced change
    new: dict[str, object]  # and after it


def _shown(db: Path) -> dict[str, object]:
    """What the database shows, in any DuckDB client: its views, the experiences per run, the
    runs view, the added views' answers (one connection: each costs ~0.1 s)."""
    with duckdb.connect(str(db), read_only=True) as con:

        def rows(sql: str) -> list[tuple]:
            return con.execute(sql).fetchall()

        names = sorted(
            r[0] for r in rows("SELECT view_name FROM duckdb_views() WHERE NOT internal")
        )
        shown: dict[str, object] = {"views": names}
        if "experiences" in names:
            shown["experiences"] = rows(
                "SELECT run_id, count(*) FROM experiences GROUP BY ALL ORDER BY 1"
            )
            shown["runs"] = rows("SELECT run_id, steps_committed FROM runs ORDER BY 1")
        for name in ("answer", "seven"):
            if name in names:
                shown[name] = rows(f"SELECT * FROM {name}")
    return shown


@pytest.fixture(scope="module")
def views_base(tmp_path_factory, collect_trace) -> Path:
    """A runs folder with two real runs (the second not yet in the views) and a database with
    the views of the first and one view another module added."""
    base = tmp_path_factory.mktemp("views")
    root = base / "disk"
    shutil.copytree(collect_trace.reference, root / "runs" / "run")
    db = root / "atg.duckdb"
    refresh_views(db, root / "runs")
    add_views(db, root / "extra", {"answer": "SELECT 42 AS answer"})
    collect_run(_request(root / "runs" / "second", steps=COMMIT_EVERY, seed=4))
    return root


def _trace_views(base: Path, root: Path, change: Callable[[Path], object]) -> ViewsCase:
    mine = base / "disk"
    shutil.copytree(root, mine)
    db = mine / "atg.duckdb"
    old = _shown(db)
    baseline, ops = record(mine, lambda: change(db))
    return ViewsCase(mine, db, baseline, ops, old, _shown(db))


def _run_views_cases(case: ViewsCase, repair: Callable[[Path], object], full: bool) -> Exploration:
    """Each crash tree: the database opens and shows the old views or the new ones, whole; the
    repair (the change made again) ends with the new ones and warns of nothing."""
    found = explore(case.root, case.baseline, case.ops, full)
    failures = list(found.broken)
    for state in found.trees.values():
        materialize(state.tree, case.root)
        try:
            assert _shown(case.db) in (case.old, case.new)
            repair(case.db)
            assert _shown(case.db) == case.new
        except Exception as exc:  # every failure is reported, with the state that caused it
            failures.append(_failure(state, exc))
    print(
        f"\npower loss: {found.points} crash points, {found.states} post-crash states, "
        f"{len(found.trees)} distinct trees"
    )
    assert not failures, _summary(failures)
    return found


def _refresh_quietly(db: Path) -> None:
    warnings: list[str] = []
    refresh_views(db, db.parent / "runs", warn=warnings.append)
    assert warnings == []


def _add_seven(db: Path) -> None:
    add_views(db, db.parent / "extra", {"seven": "SELECT 7 AS seven"})


@pytest.mark.parametrize("full", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_a_power_loss_during_a_refresh_leaves_the_old_views_or_the_new(views_base, tmp_path, full):
    case = _trace_views(tmp_path, views_base, _refresh_quietly)
    assert case.old != case.new
    assert case.new["experiences"] == [("run", STEPS), ("second", COMMIT_EVERY)]
    _run_views_cases(case, _refresh_quietly, full)


@pytest.mark.parametrize("full", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_a_power_loss_while_adding_a_view_leaves_the_old_views_or_the_new(
    views_base, tmp_path, full
):
    case = _trace_views(tmp_path, views_base, _add_seven)
    assert "seven" in case.new["views"] and "seven" not in case.old["views"]
    _run_views_cases(case, _add_seven, full)


# ----------------------------------------------------------------------- the sweep's results
SWEEP = """
truth = "{truth}"
every = 2
config = "{config}"
[grid]
policies = ["imsl", "random"]
trials = 1
budgets = [4]
"""


@dataclass
class SweepCase:
    root: Path
    sweep: object  # analyze.sweeps.spec.Sweep
    db: Path
    baseline: Disk
    ops: list[Op]
    table: pa.Table  # the uninterrupted sweep's results
    parts: dict[str, bytes]
    summary: bytes


@pytest.fixture(scope="module")
def sweep_case(tmp_path_factory, coarse_truth) -> SweepCase:
    """A tiny real sweep (2 runs of 4 actions), its runs done; then its results, summary, figure
    and view made again under the shim."""
    from analyze.sweeps.spec import load_sweep
    from analyze.sweeps.sweep import run_sweep
    from analyze.trials.runner import InlineExecutor

    base = tmp_path_factory.mktemp("sweep-power")
    (base / "c.toml").write_text("commit_every = 2\n")
    spec = base / "tiny.toml"
    spec.write_text(SWEEP.format(truth=coarse_truth, config=base / "c.toml"))
    root = base / "disk"
    sweep = load_sweep(spec, root / "sweeps")
    db = root / "atg.duckdb"
    table = run_sweep(sweep, InlineExecutor(), progress=False, db=db)
    parts = {p.name: p.read_bytes() for p in sweep.results_dir.glob("part-*.parquet")}
    summary = (sweep.out / "summary.md").read_bytes()
    shutil.rmtree(sweep.results_dir)
    for name in ("summary.md", "error_vs_actions.png"):
        (sweep.out / name).unlink()
    baseline, ops = record(root, lambda: run_sweep(sweep, InlineExecutor(), progress=False, db=db))
    return SweepCase(root, sweep, db, baseline, ops, table, parts, summary)


def _sweep_rows(db: Path) -> int:
    with duckdb.connect(str(db), read_only=True) as con:
        row = con.execute("SELECT count(*) FROM sweep_results").fetchone()
    assert row is not None
    return row[0]


@pytest.mark.parametrize("full", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_a_power_loss_during_a_sweep_keeps_every_results_part(sweep_case, full):
    """Each crash tree: every results part there is whole (the one the sweep made), the view
    reads them, and the sweep run again ends with the uninterrupted results, part for part."""
    from analyze.sweeps.sweep import run_sweep
    from analyze.trials.runner import InlineExecutor

    case = sweep_case
    results = case.sweep.results_dir.relative_to(case.root).as_posix()
    out = case.sweep.out.relative_to(case.root).as_posix()
    assert any(op.path.name.startswith(".part-") for op in case.ops)
    found = explore(case.root, case.baseline, case.ops, full)

    def parts_there(tree: Tree) -> dict[str, bytes | None]:
        return {
            rel.rsplit("/", 1)[1]: data
            for rel, data in tree.items()
            if rel.startswith(results + "/part-")
        }

    reruns = _representatives(found.trees, full, lambda tree: frozenset(parts_there(tree)))
    failures = list(found.broken)
    for key, state in found.trees.items():
        materialize(state.tree, case.root)
        try:
            there = parts_there(state.tree)
            assert there == {name: case.parts[name] for name in there}
            assert state.tree.get(f"{out}/summary.md", case.summary) == case.summary
            if there:
                assert _sweep_rows(case.db) == 2 * len(there)
            if key not in reruns:
                continue
            again = run_sweep(case.sweep, InlineExecutor(), progress=False, db=case.db)
            assert again.equals(case.table)
            assert {
                p.name: p.read_bytes() for p in case.sweep.results_dir.glob("part-*")
            } == case.parts
            assert _sweep_rows(case.db) == case.table.num_rows
        except Exception as exc:  # every failure is reported, with the state that caused it
            failures.append(_failure(state, exc))
    print(
        f"\npower loss: {found.points} crash points, {found.states} post-crash states, "
        f"{len(found.trees)} distinct trees, {len(reruns)} sweeps run again"
    )
    assert not failures, _summary(failures)


def test_a_stale_results_part_the_sweep_removed_stays_removed(sweep_case, capsys):
    """A part of a run the spec no longer has is removed, and stays removed after a power loss
    once the sweep is done (else it comes back into the view)."""
    from analyze.sweeps.sweep import run_sweep
    from analyze.trials.runner import InlineExecutor

    case = sweep_case
    run_sweep(case.sweep, InlineExecutor(), progress=False, db=case.db)  # whatever a test left
    stale = case.sweep.results_dir / "part-gone.parquet"
    stale.write_bytes(next(iter(case.parts.values())))
    baseline, ops = record(
        case.root, lambda: run_sweep(case.sweep, NoTasks(), progress=False, db=case.db)
    )
    assert Op("unlink", stale) in ops and "removing" in capsys.readouterr().out
    found = explore(case.root, baseline, ops, full=False)
    failures = list(found.broken)
    for state in found.trees.values():
        materialize(state.tree, case.root)
        try:
            assert _sweep_rows(case.db) == case.table.num_rows + 2 * (
                "part-gone.parquet" in str(state.tree.keys())
            )
        except Exception as exc:  # every failure is reported, with the state that caused it
            failures.append(_failure(state, exc))
    assert not failures, _summary(failures)


class NoTasks:
    """An executor that fails if asked to run anything: every run's results are current."""

    def map(self, fn, tasks):
        assert not tasks, f"{len(tasks)} runs were started again"
        return iter(())
