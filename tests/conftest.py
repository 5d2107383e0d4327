"""Shared test set-up and fixtures (atglab, imported first, sets headless rendering and the BLAS
kernels before anything imports mujoco or numpy).

Every helper a test module needs from elsewhere lives here (as a fixture) or in a package (the
simulator-truth helpers in lab/aspect_survey.py): no test module imports another
(tests/test_import_order.py checks it).
"""

import os
import signal
import subprocess
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

import atglab  # noqa: F401  (first of the project: it pins the BLAS kernels before numpy loads)

TESTS = Path(__file__).resolve().parent


def pytest_configure(config: pytest.Config) -> None:
    # pytest-xdist's `--dist loadfile` hands out the files with the most tests first unless told
    # otherwise; the order below is the one wanted.
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Files with slow tests first, each file's tests kept in order: with the README's workers
    (`--dist loadfile` hands out whole files in this order) the long files start at once and the
    many short ones fill the end, instead of one long file running alone at the end."""
    slow = {item.path for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: item.path not in slow)


@pytest.fixture(scope="session")
def repo_files() -> list[str]:
    """The tree's files as a clone of it would hold them (tracked, and untracked but not ignored,
    so that an uncommitted change is what is tested), relative to the repository's root."""
    listed = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=TESTS.parent,
        capture_output=True,
        check=True,
    ).stdout.split(b"\0")
    return [n for n in (name.decode() for name in listed) if n and (TESTS.parent / n).is_file()]


@pytest.fixture(scope="session")
def coarse_truth(tmp_path_factory) -> Path:
    """ORBIT ground truth from the real builder on a coarse 30-degree map (seconds, not minutes)."""
    from analyze.__main__ import main

    out = tmp_path_factory.mktemp("truth") / "truth"
    flags = ["--actions", "orbit", "--step-deg", "30", "--validate", "0", "--quiet"]
    assert main(["ground-truth", *flags, "--out", str(out)]) == 0
    return out


def _hand_lift_truth(runs: Sequence[Path], out: Path) -> Path:
    """A hand-made lift truth at OUT: the runs' own transitions, ORBIT at theta 0 on one face,
    half of them (alternately, in sorted order) of mass 0.5 and the rest of mass 0.001."""
    import json

    import pyarrow as pa

    from analyze.truth.tables import GT_EDGES, GT_MASS, GT_NODES
    from atglab.parts import read_table, write_part

    rows = [r for run in runs for r in read_table(run, "experiences").to_pylist()]
    keys = sorted({(r["aspect_before"], r["action"], r["aspect_after"]) for r in rows})
    edges = [
        {"aspect_from": s, "action": a, "aspect_to": s2, "n": 1, "mu": [0.0], "sigma": [0.0]}
        for s, a, s2 in keys
    ]
    mass = [
        {
            "face": "+z",
            "aspect_from": s,
            "action": a,
            "aspect_to": s2,
            "mass": 0.5 - 0.499 * (i % 2),
        }
        for i, (s, a, s2) in enumerate(keys)
    ]
    aspects = sorted({k[0] for k in keys} | {k[2] for k in keys})
    nodes = [
        {"aspect": a, "kind": "visual", "width_deg": None, "centre_deg": None} for a in aspects
    ]
    meta = {"actions": "orbit,grasp,lift,place"}
    for name, table, schema in (("gt_nodes", nodes, GT_NODES), ("gt_edges", edges, GT_EDGES)):
        write_part(out, name, 0, pa.Table.from_pylist(table, schema=schema), meta, schema=schema)
    write_part(out, "gt_mass", 0, pa.Table.from_pylist(mass, schema=GT_MASS), meta, schema=GT_MASS)
    summary = {"seed": 0, "step_deg": 2.0, "actions": ["ORBIT", "GRASP", "LIFT", "PLACE"]}
    (out / "summary.json").write_text(json.dumps(summary))
    return out


@pytest.fixture(scope="session")
def hand_lift_truth() -> Callable[[Sequence[Path], Path], Path]:
    """`hand_lift_truth(runs, out)`: see _hand_lift_truth."""
    return _hand_lift_truth


@pytest.fixture(scope="session")
def ray_local():
    """A local Ray with 2 CPUs for the whole session; skipped when the extra is not installed.

    Its workers inherit this environment, so PYTHONPATH gets the repository and tests/ (where
    tests' task wrappers live), as a worker of the executor under test must import them.
    """
    ray = pytest.importorskip(
        "ray", reason='Ray is not installed (the "cluster" extra: pip install -e ".[cluster]")'
    )
    paths = [str(TESTS.parent), str(TESTS), *filter(None, [os.environ.get("PYTHONPATH")])]
    previous = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join(paths)
    ray.init(num_cpus=2, include_dashboard=False, object_store_memory=80 * 1024**2)
    try:
        yield ray
    finally:
        ray.shutdown()
        if previous is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = previous


@pytest.fixture
def run_manifest():
    """`write(run_dir, **fields)`: a complete RUN_DIR/manifest.json in the collector's form,
    through atglab.manifest, with `fields` changed. The defaults commit every part on disk of the
    experiences table (`segments`), so a hand-made run reads like a collected one."""
    from atglab.manifest import Manifest, write_manifest
    from atglab.parts import list_parts
    from atglab.schemas import SCHEMA_VERSION

    def write(run_dir: Path, **fields) -> Path:
        run_dir = Path(run_dir)
        parts = len(list_parts(run_dir, "experiences"))
        values = {
            "run_id": run_dir.name,
            "seed": 1,
            "policy": "imsl",
            "reward": "diffvar",
            "actions": ["ORBIT"],
            "steps": 1,
            "commit_every": 6,
            "recording": False,
            "config": {},
            "code_version": "0.1.0+test",
            "schema_version": SCHEMA_VERSION,
            "mujoco_version": "test",
            "status": "complete",
            "steps_committed": 0,
            "segments": parts,
            "extra": {},
        }
        write_manifest(run_dir, Manifest(**(values | fields)))
        return run_dir

    return write


@pytest.fixture
def spec_manifest(run_manifest):
    """`write(spec, collect_config, status="complete", **fields)`: the manifest a collector would
    leave for a planned trial (analyze.trials.runner.TrialSpec) run with `collect_config`, with
    `fields` (which may include the manifest's own `config`) changed."""
    import json

    from atglab.config_io import to_dict

    def write(spec, collect_config, /, status: str = "complete", **fields) -> Path:
        data = {
            "run_id": spec.run_dir.name,
            "seed": spec.seed,
            "policy": spec.policy,
            "actions": list(spec.actions),
            "steps": spec.steps,
            "status": status,
            "reward": collect_config.reward,
            "config": json.loads(json.dumps(to_dict(collect_config))),
            "extra": {},
        }
        return run_manifest(spec.run_dir, **(data | fields))

    return write


# ------------------------------------------------------------------- fault injection
@dataclass(frozen=True)
class DieOnce:
    """A task wrapper whose first attempt kills its own worker, for the executor tests.

    The first call anywhere (a marker file created with O_EXCL decides, across processes) lets
    the run commit `after_commits` segments for real, then SIGKILLs the worker process from
    inside the commit, as an OOM kill or a lost node would. Every later call (the retry) runs the
    task plainly. A worker unpickles it from this module (`conftest`): tests/ is on its path.
    """

    fn: Callable[[Any], Any]
    marker: Path
    after_commits: int = 1

    def __call__(self, task: Any) -> Any:
        try:
            os.close(os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            return self.fn(task)  # not the first attempt: run normally
        from collect.logbook import RunDir

        original = RunDir.commit
        done = [0]

        def commit(run, *args, **kwargs):
            result = original(run, *args, **kwargs)
            done[0] += 1
            if done[0] >= self.after_commits:
                os.kill(os.getpid(), signal.SIGKILL)
            return result

        RunDir.commit = commit  # type: ignore[method-assign]
        return self.fn(task)


@pytest.fixture(scope="session")
def die_once() -> type[DieOnce]:
    """`die_once(fn, marker, after_commits=1)`: see DieOnce."""
    return DieOnce


# ------------------------------------------------------- short real runs as raw tables
@dataclass(frozen=True)
class RecordedRun:
    run_dir: Path
    run_id: str
    percepts: tuple  # online perception's Percepts, step -1 first
    observations: tuple  # the world's Observations, step -1 first


def _record_run(
    run_dir: Path, world, script: Sequence, run_id: str = "test-run", parts: int = 2
) -> RecordedRun:
    """Observe (step -1), run the script (steps 0..), write frames + wrenches, perceive online.

    `frames` and `wrenches` are written exactly as the collector writes them (atglab.images PNGs,
    atglab.parts parts, the schemas' step convention) while perceiving online, so a test can
    compare the online percepts with `python -m transform` on the stored tables. Actions use the
    online perception's centre estimate, as the collector's do. A script item is (action,
    params) or a function of the latest observation giving one (tests use truth to set up a
    head-on grasp).
    """
    import numpy as np

    from collect.driver import frame_row
    from transform import Perception, frame_from_observation

    perception = Perception()
    frames: list[dict] = []
    wrenches: list[dict] = []
    observations, percepts = [], []

    def sense(step: int, samples: Sequence = ()):
        obs = world.observe()
        frames.append(frame_row(run_id, step, obs))
        for sample in samples:
            wrenches.extend(_wrench_rows(run_id, step, sample.sim_time, sample.wrenches, False))
        wrenches.extend(_wrench_rows(run_id, step, obs.sim_time, obs.wrenches, True))
        percepts.append(perception.observe(frame_from_observation(obs, step)))
        observations.append(obs)
        return obs

    obs = sense(-1)
    for step, item in enumerate(script):
        action, params = item(obs) if callable(item) else item
        centre = perception.centre
        if action == "ORBIT":
            result = world.orbit(params[0], centre)
        elif action == "GRASP":
            result = world.grasp(np.asarray(params), centre)
        elif action == "RELEASE":
            result = world.release(centre)
        else:
            raise ValueError(f"unknown action {action!r}")
        obs = sense(step, result.samples)
    _write_parts(run_dir, "frames", frames, parts)
    _write_parts(run_dir, "wrenches", wrenches, parts)
    return RecordedRun(Path(run_dir), run_id, tuple(percepts), tuple(observations))


def _wrench_rows(
    run_id: str, step: int, sim_time: float, pair: Sequence, observed: bool
) -> list[dict]:
    rows = []
    for wrench in pair:
        f, t, p = wrench.force, wrench.torque, wrench.position
        rows.append(
            {
                "run_id": run_id,
                "step": step,
                "sim_time": sim_time,
                "hand": wrench.hand,
                "fx": f[0],
                "fy": f[1],
                "fz": f[2],
                "tx": t[0],
                "ty": t[1],
                "tz": t[2],
                "px": p[0],
                "py": p[1],
                "pz": p[2],
                "observed": observed,
            }
        )
    return rows


def _write_parts(run_dir: Path, table: str, rows: list[dict], parts: int) -> None:
    """Rows as `parts` parts (several, to exercise multi-part reading), split by step."""
    import numpy as np

    from atglab.parts import file_metadata, write_part

    steps = sorted({r["step"] for r in rows})
    chunks = np.array_split(np.array(steps), parts)
    for index, chunk in enumerate(c for c in chunks if len(c)):
        keep = set(chunk.tolist())
        part = [r for r in rows if r["step"] in keep]
        write_part(
            run_dir, table, index, {k: [r[k] for r in part] for k in part[0]}, file_metadata("test")
        )


@pytest.fixture(scope="session")
def record_run() -> Callable[..., RecordedRun]:
    """`record_run(run_dir, world, script, run_id="test-run", parts=2)`: see _record_run."""
    return _record_run


# ------------------------------------------------------- a short real collector run
def collect_imsl_orbit(out: Path, steps: int) -> Path:
    """A real imsl ORBIT-only collector run (seed 3, no recording) of `steps` actions at OUT."""
    from collect.collector import RunRequest, collect_run
    from collect.settings import CollectConfig

    outcome = collect_run(
        RunRequest(
            out=out,
            steps=steps,
            seed=3,
            policy="imsl",
            actions=("ORBIT",),
            config=CollectConfig(),
            recording=False,
            progress=False,
        )
    )
    assert outcome.manifest.status == "complete"
    return out


@pytest.fixture(scope="session")
def short_orbit_run(tmp_path_factory) -> Path:
    """A 20-action real imsl ORBIT run (seed 3), shared read-only by the tests that need one."""
    return collect_imsl_orbit(tmp_path_factory.mktemp("runs") / "imsl-orbit-20", 20)


@pytest.fixture(scope="session")
def collect_orbit_run() -> Callable[[Path, int], Path]:
    """`collect_orbit_run(out, steps)`: see collect_imsl_orbit."""
    return collect_imsl_orbit


@dataclass(frozen=True)
class TinyCollect:
    """A tiny real collect (6 actions, seed 5, 160x120 camera, commits of 2, no recordings):
    `args(out, *extra)` is its command line, `reference` the run it gives, committed whole."""

    config: Path
    reference: Path
    steps: int = 6

    def args(self, out: Path, *extra: str, config: Path | None = None) -> list[str]:
        """The command line into `out`, with `extra` flags (and another `config` file)."""
        return [
            *("--steps", str(self.steps), "--seed", "5", "--out", str(out)),
            *("--config", str(config or self.config), "--quiet", "--no-recording", *extra),
        ]


@pytest.fixture(scope="session")
def tiny_collect(tmp_path_factory) -> TinyCollect:
    """The tiny collect of TinyCollect, run once per session (tests copy `reference`)."""
    from collect.__main__ import main

    config = tmp_path_factory.mktemp("config") / "tiny.toml"
    config.write_text("commit_every = 2\n[world.camera]\nwidth = 160\nheight = 120\n")
    tiny = TinyCollect(config, tmp_path_factory.mktemp("ref") / "runs" / "ref")
    assert main(tiny.args(tiny.reference)) == 0
    return tiny
