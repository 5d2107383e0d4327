"""A `--config FILE` read and range-checked as a whole, before anything is built or written.

The dataclasses check their types (atglab.config_io); this checks the values a run can actually
use, so `timestep = -0.005` or `camera.width = 100000` is one line naming the field instead of a
MuJoCo hang or a traceback halfway into a run. Every float anywhere must be finite; the ranges
below are those the simulator and the renderer support, not tuning advice.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from atglab.config_io import ConfigError, from_dict, load_toml
from collect.settings import CollectConfig
from learn._rewards import REWARDS

MAX_PIXELS = 4096  # per side: larger offscreen buffers fail or exhaust memory
MAX_TIME = 60.0  # s of simulated time for one timeout or settle: longer is a hang, not a run
MIN_TAG = 0.01  # m: a smaller tag spans under two pixels at the orbit radius


def _positive(v: float) -> bool:
    return v > 0


def _between(lo: float, hi: float) -> Callable[[float], bool]:
    return lambda v: lo <= v <= hi


# dotted field -> (test, what it must be)
_RULES: dict[str, tuple[Callable[[Any], bool], str]] = {
    "commit_every": (_between(1, 1_000_000), "between 1 and 1000000"),
    "reward": (lambda v: v in REWARDS, f"one of {', '.join(REWARDS)}"),
    "world.camera.width": (_between(16, MAX_PIXELS), f"between 16 and {MAX_PIXELS} pixels"),
    "world.camera.height": (_between(16, MAX_PIXELS), f"between 16 and {MAX_PIXELS} pixels"),
    "world.camera.fovy_deg": (lambda v: 1.0 <= v <= 170.0, "between 1 and 170 degrees"),
    "world.camera.height_m": (_between(0.1, 5.0), "between 0.1 and 5 m"),
    "world.cube.size": (_between(0.02, 2.0), "between 0.02 and 2 m"),
    "world.cube.distance": (_between(0.3, 5.0), "between 0.3 and 5 m"),
    "world.cube.position_jitter": (_between(0.0, 1.0), "between 0 and 1 m"),
    "world.control.timestep": (_between(1e-4, 0.05), "between 0.0001 and 0.05 s"),
    "world.control.orbit_timeout": (_between(0.01, MAX_TIME), f"between 0.01 and {MAX_TIME} s"),
    "world.control.grasp_timeout": (_between(0.01, MAX_TIME), f"between 0.01 and {MAX_TIME} s"),
    "world.control.settle_time": (_between(0.0, MAX_TIME), f"between 0 and {MAX_TIME} s"),
    "world.control.squeeze_cos_min": (_between(0.0, 1.0), "between 0 and 1"),
    "world.noise.pixel_noise": (_between(0.0, 255.0), "between 0 and 255 (8-bit levels)"),
    # Physics steps per control update: beyond 100 the controllers update less than every 0.5 s.
    "world.control.control_period": (_between(1, 100), "between 1 and 100"),
    # Noise std far above what any real sensor or base shows is a typo, and breaks the images.
    "world.noise.orbit_slip_per_rad": (_between(0.0, 1.0), "between 0 and 1"),
    "world.noise.orbit_slip_min": (_between(0.0, 1.0), "between 0 and 1 rad"),
    "world.noise.radius_error": (_between(0.0, 0.5), "between 0 and 0.5 m"),
    "world.noise.heading_error": (_between(0.0, 0.5), "between 0 and 0.5 rad"),
    "world.noise.depth_noise_a": (_between(0.0, 0.5), "between 0 and 0.5 m"),
    "world.noise.depth_noise_b": (_between(0.0, 0.5), "between 0 and 0.5 1/m"),
    "world.noise.force_noise": (_between(0.0, 100.0), "between 0 and 100 N"),
    "world.noise.torque_noise": (_between(0.0, 10.0), "between 0 and 10 N m"),
}
# Every number anywhere: no setting means anything past a million, and a positive number below
# 1e-9 (5e-324 as a prior width) only overflows what is computed from it.
MAX_MAGNITUDE = 1e6
MIN_POSITIVE = 1e-9
# Every other number of these tables must be > 0 (gains, speeds, tolerances, radii).
_POSITIVE_TABLES = ("world.control",)
_NON_NEGATIVE_TABLES = ("world.noise", "world.grasp_thresholds")


def _leaves(obj: Any, where: str = "") -> Iterator[tuple[str, Any]]:
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        path = f"{where}.{f.name}" if where else f.name
        if dataclasses.is_dataclass(value):
            yield from _leaves(value, path)
        else:
            yield path, value


def _numbers(value: Any) -> Iterator[float | int]:
    if isinstance(value, tuple | list):
        for v in value:
            yield from _numbers(v)
    elif isinstance(value, float | int) and not isinstance(value, bool):
        yield value  # an int as it is: a huge one has no float


def check_config(config: CollectConfig) -> None:
    """Raise ConfigError naming the first field whose value a run cannot use."""
    for path, value in _leaves(config):
        if any(isinstance(v, float) and not math.isfinite(v) for v in _numbers(value)):
            raise ConfigError(f"{path} must be finite, got {value!r}")
        if any(abs(v) > MAX_MAGNITUDE for v in _numbers(value)):
            raise ConfigError(f"{path} must be at most {MAX_MAGNITUDE:g} in size, got {value!r}")
        if any(0 < abs(v) < MIN_POSITIVE for v in _numbers(value)):
            raise ConfigError(
                f"{path} must be 0 or at least {MIN_POSITIVE:g} in size, got {value!r}"
            )
        table = path.rsplit(".", 1)[0]
        if path in _RULES:
            test, what = _RULES[path]
            if not test(value):
                raise ConfigError(f"{path} must be {what}, got {value!r}")
        elif isinstance(value, int | float) and not isinstance(value, bool):
            if table in _POSITIVE_TABLES and not value > 0:
                raise ConfigError(f"{path} must be > 0, got {value!r}")
            if table in _NON_NEGATIVE_TABLES and not value >= 0:
                raise ConfigError(f"{path} must be >= 0, got {value!r}")
    world = config.world
    if not MIN_TAG <= world.cube.tag_size <= world.cube.size:
        raise ConfigError(
            f"world.cube.tag_size must be between {MIN_TAG} m and world.cube.size "
            f"({world.cube.size}), got {world.cube.tag_size!r}"
        )
    for axis, lo, hi in zip("xyz", world.grasp_low, world.grasp_high, strict=True):
        if not lo < hi:
            raise ConfigError(
                f"world.grasp_low must be below world.grasp_high on every axis; {axis}: "
                f"{lo!r} >= {hi!r}"
            )


def load_config(path: Path | None) -> CollectConfig:
    """The CollectConfig of a TOML file (the embedded defaults without one), checked."""
    if path is None:
        return CollectConfig()
    return config_from_data(load_toml(path), path)


def config_from_data(data: dict[str, Any], path: Path) -> CollectConfig:
    """The CollectConfig of the tables of the TOML file `path`, checked."""
    try:
        config = from_dict(CollectConfig, data)
        check_config(config)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from exc
    return config
