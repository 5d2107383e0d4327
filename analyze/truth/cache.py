"""Ground truth per object and action set, built on first use (`python -m analyze score`).

A run is scored against ROOT/OBJECT-ACTIONS/, built with `analyze ground-truth`'s defaults the
first time a run needs it (or a folder that command wrote with those defaults), in a hidden folder
renamed into place when complete, so an interrupted build leaves nothing half-made.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path

from analyze.truth.ground_truth import DEFAULT_DIR, BuildDefaults, build, truth_dir
from analyze.truth.lift_map import symmetric
from atglab.objects import DEFAULT_OBJECT


def cache_dir(obj: str, actions: Sequence[str], root: Path = DEFAULT_DIR) -> Path:
    """ROOT/OBJECT-ACTIONS, e.g. data/ground_truth/ARcube-orbit-grasp."""
    return Path(root) / f"{obj}-{'-'.join(a.lower() for a in actions)}"


def _built_for(folder: Path, obj: str, actions: Sequence[str]) -> bool:
    """Whether `folder` holds a finished default-seed, default-step truth of `obj` and `actions`
    (its summary.json, written last, says so; the ARcube's summary names no object), with the
    default lift map where LIFT's truth of `obj` has one (a cube: analyze.truth.lift_map)."""
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return False
    d = BuildDefaults()
    return (
        isinstance(summary, dict)
        and tuple(summary.get("actions", ())) == tuple(actions)
        and summary.get("object", DEFAULT_OBJECT) == obj
        and summary.get("seed") == d.seed
        and summary.get("step_deg") == d.step_deg
        and not summary.get("grasp_refine_deg")
        and (
            "LIFT" not in actions
            or not symmetric(obj)
            or summary.get("lift_map_grid") == [int(v) for v in d.lift_map_grid.split(",")]
        )
    )


def find_truth(obj: str, actions: Sequence[str], root: Path = DEFAULT_DIR) -> Path | None:
    """The folder of an existing truth for `obj` and `actions` under `root`, None if none yet."""
    for folder in (cache_dir(obj, actions, root), truth_dir(obj, Path(root))):
        if _built_for(folder, obj, actions):
            return folder
    return None


def cached_truth(
    obj: str, actions: Sequence[str], root: Path = DEFAULT_DIR, progress: bool = True
) -> Path:
    """The truth folder for `obj` and `actions`, built with the defaults if there is none."""
    found = find_truth(obj, actions, root)
    if found is not None:
        return found
    out = cache_dir(obj, actions, root)
    d = BuildDefaults()
    print(
        f"building the ground truth of {obj} with {','.join(a.lower() for a in actions)} "
        f"into {out} (first use; docs/results.md has the times)",
        file=sys.stderr,
    )
    staging = out.parent / f".{out.name}.building-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    try:
        build(
            staging,
            tuple(actions),
            d.seed,
            d.step_deg,
            d.validate,
            _grid(d.grasp_grid),
            d.grasp_starts,
            progress,
            obj,
        )
        try:
            staging.rename(out)
        except OSError:
            if not _built_for(out, obj, actions):  # not another build finished first
                raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return out


def _grid(text: str) -> tuple[int, int, int]:
    x, y, z = (int(v) for v in text.split(","))
    return x, y, z
