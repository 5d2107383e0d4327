"""How far an action moved the object: the change between two true object poses.

Evaluation only (the benchmark, the tests, a run's `poses` table): the robot never sees the true
pose. Positions are in m, quaternions (w, x, y, z), angles in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from atglab.angles import wrap_scalar


@dataclass(frozen=True)
class PoseChange:
    moved: float  # m, horizontal displacement of the centre
    yaw: float  # rad, signed turn about the vertical (of the object's x axis, seen from above)
    tilt: float  # rad, angle between the object's z axis before and after: > 0 if it tipped


def _rotation(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = (float(v) for v in np.asarray(quat, float) / np.linalg.norm(quat))
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def pose_change(
    pos_before: np.ndarray, quat_before: np.ndarray, pos_after: np.ndarray, quat_after: np.ndarray
) -> PoseChange:
    """The object's displacement, turn and tilt from one pose to the next."""
    before, after = _rotation(quat_before), _rotation(quat_after)
    moved = float(np.linalg.norm(np.asarray(pos_after, float)[:2] - np.asarray(pos_before)[:2]))
    heading = [math.atan2(r[1, 0], r[0, 0]) for r in (before, after)]
    cos_tilt = float(np.clip(before[:, 2] @ after[:, 2], -1.0, 1.0))
    return PoseChange(moved, wrap_scalar(heading[1] - heading[0]), math.acos(cos_tilt))
