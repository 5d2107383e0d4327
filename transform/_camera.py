"""The head camera's pinhole model and pose: pixels + depth <-> world points.

Conventions (collect/observation.py): `cam_quat` (w, x, y, z) rotates camera-frame vectors into the
world; the camera frame is MuJoCo/OpenGL's (looks along -z, +y up). Pixel maths here uses the
OpenCV camera frame (x right, y down, z forward), which is the GL frame with y and z negated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_CV_TO_GL = np.diag([1.0, -1.0, -1.0])


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z); normalises a slightly off-unit input."""
    w, x, y, z = np.asarray(quat, dtype=np.float64) / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@dataclass(frozen=True)
class Camera:
    fx: float
    fy: float
    cx: float
    cy: float
    cv_to_world: np.ndarray  # (3, 3) rotation, OpenCV camera frame -> world
    position: np.ndarray  # (3,) world

    @classmethod
    def from_pose(
        cls, fx: float, fy: float, cx: float, cy: float, cam_pos: np.ndarray, cam_quat: np.ndarray
    ) -> Camera:
        rotation = quat_to_matrix(cam_quat) @ _CV_TO_GL
        return cls(
            float(fx),
            float(fy),
            float(cx),
            float(cy),
            rotation,
            np.asarray(cam_pos, dtype=np.float64),
        )

    def rays(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(N, 3) OpenCV-frame rays with unit z through pixels (u, v)."""
        u, v = np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64)
        # Filled in place: the same values as stacking the three columns, without the temporaries
        # (perception casts several of these small batches per tag and frame).
        out = np.empty((*u.shape, 3))
        np.subtract(u, self.cx, out=out[..., 0])
        out[..., 0] /= self.fx
        np.subtract(v, self.cy, out=out[..., 1])
        out[..., 1] /= self.fy
        out[..., 2] = 1.0
        return out

    def to_world(self, points_cv: np.ndarray) -> np.ndarray:
        return np.asarray(points_cv) @ self.cv_to_world.T + self.position

    def direction_to_world(self, vectors_cv: np.ndarray) -> np.ndarray:
        return np.asarray(vectors_cv) @ self.cv_to_world.T

    def level_right(self) -> np.ndarray:
        """The image's left-to-right direction, levelled: the camera x axis made horizontal."""
        right = self.cv_to_world[:, 0].copy()
        right[2] = 0.0
        norm = float(np.linalg.norm(right))
        # A camera looking straight down has no level right; its x axis is then used as is.
        return right / norm if norm > 1e-9 else self.cv_to_world[:, 0].copy()
