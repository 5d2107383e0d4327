"""Shared test set-up: headless rendering before anything imports mujoco; shared fixtures."""

import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

TESTS = Path(__file__).resolve().parent


@pytest.fixture(scope="session")
def coarse_truth(tmp_path_factory) -> Path:
    """ORBIT ground truth from the real builder on a coarse 30-degree map (seconds, not minutes)."""
    from analyze.__main__ import main

    out = tmp_path_factory.mktemp("truth") / "truth"
    flags = ["--actions", "orbit", "--step-deg", "30", "--validate", "0", "--quiet"]
    assert main(["ground-truth", *flags, "--out", str(out)]) == 0
    return out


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
    leave for a planned trial (analyze.trials.TrialSpec) run with `collect_config`, with `fields`
    (which may include the manifest's own `config`) changed."""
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
