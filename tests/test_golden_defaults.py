"""Golden fingerprints of the default outputs: a change to any default output fails here.

The commands, on the defaults (run by two worker processes, each running its commands one after
another as `python -m` runs them, so the imports are paid twice, not once a command; the outputs
are those of one fresh process per command):

- `collect --steps 100 --seed 0 --actions A --no-recording` for A = orbit, orbit,grasp (imsl),
  and `--policy random --actions orbit`; the same imsl runs with `--steps 40` for seeds 1 and 2
  (the seeds' own draws, at less than half the cost);
- `learn replay RUN --reward R` on each of those runs for R = meanvar (the default) and diffvar;
- `collect --object O --steps 40 ...` (imsl, orbit,grasp, seed 0) for every other catalogue
  object, then `learn library` over one run per object (the ARcube's is the seed-0 run above);
- `use identify --episodes 5` on that library (one episode per object), and again with the
  swap monitor on (`--monitor 4 --swap`).

A fingerprint is the sha256 of a table's content as `atglab.parts.read_table` reads it (rows
stably sorted by `step` where the table has one, one chunk, no schema metadata, written as an
Arrow IPC stream), of a run's checkpoint files, or of a JSON output with the version stamps
removed. The key-value metadata of the Parquet parts and the manifest are pinned too, as `meta:`
keys, with only the version stamps (code_version, run_code_version, mujoco_version) and the
manifest's part checksums (digests of bytes that carry the code version) left out:
a change that only retires a config field shows there and not in the tables. Identification's
`wall_s_per_action` is wall time, never the same twice, and is left out as well.

Regenerate tests/golden/defaults-seed0-2.json (only for a change meant to change a default
output; say so in its commit):

    python tests/test_golden_defaults.py

`--out FILE` writes elsewhere, `--work DIR` keeps the runs, and `--seeds 3 --out FILE`
fingerprints other seeds (a negative twin: every table differs from seed 0's).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import threading
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

GOLDEN = Path(__file__).resolve().parent / "golden" / "defaults-seed0-2.json"
SEEDS = (0, 1, 2)
STEPS = 100  # the first seed's runs
SHORT_STEPS = 40  # the other seeds' runs and the other objects' library runs
ACTION_SETS = ("orbit", "orbit,grasp")
REWARDS = ("meanvar", "diffvar")
OBJECTS = ("ARcube", "ARcube-mirror", "ARcube-sparse", "ARbox", "ARslab")  # atglab/objects.toml
EPISODES = len(OBJECTS)
RAW = ("experiences", "poses", "frames", "wrenches")
REPLAYED = ("atg_nodes", "atg_edges", "values")
# Stamps of the code and library versions: not behaviour. Wall time: never the same twice.
# Version stamps, wall time, and the manifest's part checksums: digests of the parts' bytes, which
# carry the code version (the parts' contents are pinned by the table fingerprints).
UNSTABLE = ("code_version", "run_code_version", "mujoco_version", "wall_s_per_action", "checksums")
WORKERS = max(1, min(2, os.cpu_count() or 1))


# ------------------------------------------------------------------ fingerprints
def _sha(data: bytes | pa.Buffer) -> str:
    return hashlib.sha256(data).hexdigest()


def table_digest(table: pa.Table) -> str:
    """sha256 of the table as one Arrow IPC stream: stably sorted by step, one chunk, no
    schema metadata (what `atglab.parts.read_table` gives has none)."""
    if "step" in table.column_names:
        table = table.sort_by("step")
    table = table.drop_columns([c for c in UNSTABLE if c in table.column_names])
    table = table.replace_schema_metadata(None).combine_chunks()
    sink = pa.BufferOutputStream()
    with pa.ipc.new_stream(sink, table.schema) as writer:
        writer.write_table(table)
    return _sha(sink.getvalue())


def _stable(value: Any) -> Any:
    """`value` (parsed JSON) without the UNSTABLE keys, at any depth."""
    if isinstance(value, dict):
        return {k: _stable(v) for k, v in value.items() if k not in UNSTABLE}
    if isinstance(value, list):
        return [_stable(v) for v in value]
    return value


def json_digest(value: Any) -> str:
    return _sha(json.dumps(_stable(value), sort_keys=True).encode())


def json_file_digest(path: Path, drop: Iterable[str] = ()) -> str:
    data = json.loads(path.read_text())
    for key in drop:
        data.pop(key)
    return json_digest(data)


def parts_meta_digest(folder: Path, keep: Callable[[dict], bool] = lambda meta: True) -> str:
    """sha256 of the key-value metadata of every part in `folder` (by part name) that `keep`,
    values that are JSON objects or lists without their UNSTABLE keys (the library's `runs`
    list carries each run's code version)."""
    found = {}
    for path in sorted(folder.glob("part-*.parquet")):
        raw = pq.read_schema(path).metadata or {}
        meta = {k.decode(): v.decode() for k, v in raw.items()}
        if keep(meta):
            found[path.name] = {
                k: _stable(json.loads(v)) if v.startswith(("{", "[")) else v
                for k, v in meta.items()
                if k not in UNSTABLE
            }
    assert found, f"{folder}: no parts"
    return json_digest(found)


def collect_prints(run: Path) -> dict[str, str]:
    from atglab.parts import read_table

    out = {name: table_digest(read_table(run, name)) for name in RAW}
    checkpoints = sorted((run / "checkpoints").glob("state-*.json"))
    assert checkpoints, f"{run}: no checkpoints"
    digest = hashlib.sha256()
    for path in checkpoints:
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    out["checkpoints"] = digest.hexdigest()
    out["meta:manifest"] = json_file_digest(run / "manifest.json")
    for name in RAW:
        out[f"meta:{name}"] = parts_meta_digest(run / name)
    return out


def replay_prints(run: Path, reward: str) -> dict[str, str]:
    from atglab.parts import read_table

    out = {}
    for name in REPLAYED:
        table = read_table(run, name)
        mine = table.filter(pc.equal(table.column("reward_fn"), reward))
        assert mine.num_rows, f"{run / name}: no rows of reward {reward}"
        out[name] = table_digest(mine)
        out[f"meta:{name}"] = parts_meta_digest(run / name, lambda m: m["reward_fn"] == reward)
    # The graph's JSON repeats the learner config, pinned with the parts' metadata.
    out["atg.json"] = json_file_digest(run / "atg" / f"{reward}.json", drop=["learner_config"])
    out["atg.dot"] = _sha((run / "atg" / f"{reward}.dot").read_bytes())
    return out


def _own_table(folder: Path, name: str) -> pa.Table:
    """A table outside the run contract (atglab.schemas), read with atglab's reader against
    the schema its first part carries: no import of the module that defines it."""
    from atglab.parts import list_parts, read_table

    parts = list_parts(folder, name)
    assert parts, f"{folder / name}: no parts"
    return read_table(folder, name, schema=pq.read_schema(parts[0]).remove_metadata())


def library_prints(models: Path) -> dict[str, str]:
    out = {}
    for obj in OBJECTS:
        folder = models / obj
        for name in ("model_nodes", "model_edges"):
            out[f"{obj}/{name}"] = table_digest(_own_table(folder, name))
            out[f"meta:{obj}/{name}"] = parts_meta_digest(folder / name)
        for name in ("model.json", "ring.json"):
            out[f"{obj}/{name}"] = json_file_digest(folder / name)
    return out


def identify_prints(out_dir: Path) -> dict[str, str]:
    out = {}
    for name in ("episodes", "belief_trace"):
        table = _own_table(out_dir, name)
        assert table.num_rows, f"{out_dir / name}: empty"
        out[name] = table_digest(table)
        out[f"meta:{name}"] = parts_meta_digest(out_dir / name)
    out["summary.json"] = json_file_digest(out_dir / "summary.json")
    return out


# ------------------------------------------------------------------ the runs
def run_id(policy: str, actions: str, seed: int, obj: str = "ARcube") -> str:
    """The run folder name `collect` gives these flags by default."""
    name = f"{policy}-{actions.replace(',', '-')}-seed{seed}"
    return name if obj == "ARcube" else f"{obj}-{name}"


# A worker: one Python process that runs the `python -m` commands it is sent (a JSON argv a
# line) one after another, each as `python -m` runs it, and answers with each exit code; the
# imports are paid once per worker, not once per command.
_DRIVER = """
import json, os, runpy, sys
answer = os.fdopen(os.dup(1), "w")
os.dup2(2, 1)  # what the commands print goes to the log, not into the answers
for line in sys.stdin:
    sys.argv = json.loads(line)
    code = 0
    try:
        runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)
    except SystemExit as exc:
        code = exc.code
    sys.stdout.flush()
    print(json.dumps(code), file=answer, flush=True)
"""


class _Workers:
    """`run(argv)` runs `python -m ARGV` in this thread's worker, started in `work` (nothing
    lands in the repository); a command that exits non-zero fails with the worker's stderr."""

    def __init__(self, work: Path) -> None:
        self.work = work
        self.local = threading.local()
        self.started: list[tuple[subprocess.Popen, Any]] = []

    def run(self, argv: list[str]) -> None:
        if not hasattr(self.local, "proc"):
            log = tempfile.TemporaryFile("w+")
            self.local.proc = subprocess.Popen(
                [sys.executable, "-c", _DRIVER],
                cwd=self.work,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=log,
                text=True,
            )
            self.local.log = log
            self.started.append((self.local.proc, log))
        proc, log = self.local.proc, self.local.log
        assert proc.stdin is not None and proc.stdout is not None
        proc.stdin.write(json.dumps(argv) + "\n")
        proc.stdin.flush()
        answer = proc.stdout.readline()
        if answer.strip() not in ("0", "null"):
            log.seek(0)
            raise AssertionError(f"python -m {' '.join(argv)}: exit {answer!r}\n{log.read()}")

    def close(self) -> None:
        for proc, log in self.started:
            if proc.stdin is not None:
                proc.stdin.close()
            proc.wait()
            log.close()


def _collect_argv(
    work: Path, first_seed: int, policy: str, actions: str, seed: int, obj: str = "ARcube"
) -> tuple[Path, list[str]]:
    """The run's folder and argv: STEPS for the ARcube at the first seed, SHORT_STEPS else."""
    out = work / "runs" / run_id(policy, actions, seed, obj)
    steps = STEPS if seed == first_seed and obj == "ARcube" else SHORT_STEPS
    argv = ["collect", "--steps", str(steps), "--seed", str(seed), "--actions", actions]
    if policy != "imsl":
        argv += ["--policy", policy]
    if obj != "ARcube":
        argv += ["--object", obj]
    return out, [*argv, "--no-recording", "--quiet", "--out", str(out)]


def _run_all(workers: _Workers, tasks: dict[str, tuple[list[str], list[str]]]) -> None:
    """Run tasks {name: (argv, names it needs)} on WORKERS threads (each with its worker), each
    thread taking the first task, in the order given, whose needs are done: a task that waits
    never holds a thread another could use. The first failure stops the rest and is raised."""
    names = list(tasks)
    started: set[str] = set()
    done: set[str] = set()
    failed: list[BaseException] = []
    change = threading.Condition()

    def loop() -> None:
        while True:
            with change:
                while True:
                    if failed or len(started) == len(names):
                        return
                    ready = [n for n in names if n not in started and done.issuperset(tasks[n][1])]
                    if ready:
                        break
                    change.wait()
                name = ready[0]
                started.add(name)
            try:
                workers.run(tasks[name][0])
            except BaseException as exc:
                with change:
                    failed.append(exc)
                    change.notify_all()
                return
            with change:
                done.add(name)
                change.notify_all()

    threads = [threading.Thread(target=loop) for _ in range(WORKERS)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    if failed:
        raise failed[0]


def fingerprints(work: Path, seeds: tuple[int, ...] = SEEDS) -> dict[str, dict[str, str]]:
    """Run every command of the module docstring under `work` and fingerprint the outputs, as
    {section: {key: sha256}}. The library and identification use seeds[0]."""
    golden_runs = [("imsl", a, s) for s in seeds for a in ACTION_SETS]
    golden_runs.append(("random", "orbit", seeds[0]))
    cube = ("imsl", "orbit,grasp", seeds[0])  # also the ARcube's run in the library
    objects = [(*cube, obj) for obj in OBJECTS[1:]]
    runs = [work / "runs" / run_id(*r) for r in golden_runs]
    library = [work / "runs" / run_id(*r) for r in [cube, *objects]]
    models = work / "models"
    flags = ["--models", str(models), "--episodes", str(EPISODES), "--seed", str(seeds[0])]
    flags += ["--no-recording", "--quiet"]
    identify = {"identify/default": [], "identify/swap-monitor": ["--monitor", "4", "--swap"]}
    # In order of priority: the library's runs, the library (the longest command) and the
    # identification on it, the other runs, the replays.
    tasks: dict[str, tuple[list[str], list[str]]] = {}
    for r in [cube, *objects]:
        out, argv = _collect_argv(work, seeds[0], *r)
        tasks[str(out)] = (argv, [])
    argv = ["learn", "library", *map(str, library), "--out", str(models)]
    tasks["library"] = (argv, [str(r) for r in library])
    for section, extra in identify.items():
        # One DuckDB file each: two writers of one file at once would refuse each other.
        argv = ["use", "identify", *flags, *extra, "--out", str(work / section)]
        tasks[section] = ([*argv, "--db", str(work / f"{section}.duckdb")], ["library"])
    for r in golden_runs:
        out, argv = _collect_argv(work, seeds[0], *r)
        tasks.setdefault(str(out), (argv, []))
    for run in runs:
        for reward in REWARDS:
            argv = ["learn", "replay", str(run), "--reward", reward]
            tasks[f"{run}/{reward}"] = (argv, [str(run)])
    workers = _Workers(work)
    try:
        _run_all(workers, tasks)
    finally:
        workers.close()
    prints = {}
    for run in runs:
        prints[f"collect/{run.name}"] = collect_prints(run)
        for reward in REWARDS:
            prints[f"replay/{run.name}/{reward}"] = replay_prints(run, reward)
    prints["library"] = library_prints(models)
    for section in identify:
        prints[section] = identify_prints(work / section)
    return prints


# ------------------------------------------------------------------ the tests
@pytest.fixture(scope="module")
def golden() -> dict[str, dict[str, str]]:
    return json.loads(GOLDEN.read_text())["fingerprints"]


@pytest.fixture(scope="module")
def current(tmp_path_factory) -> dict[str, dict[str, str]]:
    return fingerprints(tmp_path_factory.mktemp("golden"))


def _changed(golden: dict, current: dict, stage: str, meta: bool) -> list[str]:
    sections = sorted(s for s in golden.keys() | current.keys() if s.split("/")[0] == stage)
    assert sections, f"no {stage} sections"
    changed = []
    for section in sections:
        want, got = golden.get(section, {}), current.get(section, {})
        for key in sorted(want.keys() | got.keys()):
            if key.startswith("meta:") == meta and want.get(key) != got.get(key):
                changed.append(f"{section}: {key}")
    return changed


REGEN = "if the change is meant, regenerate: python tests/test_golden_defaults.py"


@pytest.mark.slow
@pytest.mark.parametrize("stage", ["collect", "replay", "library", "identify"])
def test_default_tables_match_the_golden_fingerprints(golden, current, stage) -> None:
    changed = _changed(golden, current, stage, meta=False)
    assert not changed, f"default {stage} output changed in:\n" + "\n".join(changed) + f"\n{REGEN}"


@pytest.mark.slow
@pytest.mark.parametrize("stage", ["collect", "replay", "library", "identify"])
def test_default_metadata_matches_the_golden_fingerprints(golden, current, stage) -> None:
    changed = _changed(golden, current, stage, meta=True)
    assert not changed, (
        f"default {stage} metadata (Parquet key-value metadata or manifest, version stamps left "
        "out) changed in:\n" + "\n".join(changed) + f"\n{REGEN}"
    )


@pytest.mark.slow
def test_the_fingerprints_tell_the_seeds_apart(current) -> None:
    """Every seed's tables differ from every other's: a fingerprint that ignored its input
    would pass the comparisons above for nothing."""
    for actions in ACTION_SETS:
        for table in (*RAW, "checkpoints"):
            prints = {current[f"collect/{run_id('imsl', actions, s)}"][table] for s in SEEDS}
            assert len(prints) == len(SEEDS), (actions, table)
        for reward in REWARDS:
            runs = [f"replay/{run_id('imsl', actions, s)}/{reward}" for s in SEEDS]
            assert len({current[r]["atg_edges"] for r in runs}) == len(SEEDS), (actions, reward)
    assert (
        current["identify/default"]["belief_trace"]
        != current["identify/swap-monitor"]["belief_trace"]
    )


def test_the_table_digest_sees_content_and_ignores_chunks_and_metadata() -> None:
    table = pa.table({"step": [1, 0, 2], "x": [0.5, 0.25, 1.0]})
    digest = table_digest(table)
    rechunked = pa.concat_tables([table.slice(1, 1), table.slice(0, 1), table.slice(2)])
    assert table_digest(rechunked.replace_schema_metadata({"code_version": "x"})) == digest
    assert table_digest(table.take([1, 0, 2])) == digest  # the same rows in step order
    assert table_digest(table.set_column(1, "x", pa.array([0.5, 0.25, 1.0 + 1e-15]))) != digest
    assert table_digest(table.append_column("y", pa.array([1, 2, 3]))) != digest
    assert json_digest({"a": 1, "code_version": "x"}) == json_digest({"a": 1})
    assert json_digest({"a": 1}) != json_digest({"a": 2})


# ------------------------------------------------------------------ regeneration
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python tests/test_golden_defaults.py",
        description="Run the default commands and write their fingerprints.",
    )
    parser.add_argument("--out", type=Path, default=GOLDEN, help=f"default {GOLDEN.name}")
    parser.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    parser.add_argument("--work", type=Path, default=None, help="keep the runs here")
    args = parser.parse_args(argv)
    if args.seeds != list(SEEDS) and args.out == GOLDEN:
        parser.error(f"--seeds other than {list(SEEDS)} need --out (not the golden file)")
    with tempfile.TemporaryDirectory() as tmp:
        work = args.work or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        prints = fingerprints(work, tuple(args.seeds))
    doc = {
        "regenerate": "python tests/test_golden_defaults.py",
        "steps": {"first_seed": STEPS, "other_seeds_and_objects": SHORT_STEPS},
        "seeds": args.seeds,
        "fingerprints": prints,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    print(f"wrote {sum(map(len, prints.values()))} fingerprints to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
