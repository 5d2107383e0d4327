"""What the robot senses after an action: plain records, no simulator types.

Camera convention (MuJoCo/OpenGL): the camera looks along its -z axis with +y up in the image;
`cam_quat` (w, x, y, z) rotates camera-frame vectors into the world frame. Pixel (u, v) has u to the
right and v down; a point at camera-frame (x, y, z) projects to u = cx + fx * x / -z,
v = cy - fy * y / -z. Depth is the distance along the optical axis in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from atglab.sensor_noise import ImageNoise


@dataclass(frozen=True)
class CameraIntrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def matrix(self) -> np.ndarray:
        """The OpenCV camera matrix (x right, y down, z forward)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Wrench:
    """A tared wrist force/torque reading, in the world frame, at the wrist site `position`."""

    hand: str  # "left" or "right"
    force: np.ndarray  # (3,) N, force the world exerts on the hand (tared)
    torque: np.ndarray  # (3,) N m
    position: np.ndarray  # (3,) m, world position of the wrist site


@dataclass(frozen=True)
class Observation:
    sim_time: float
    rgb: np.ndarray  # (H, W, 3) uint8, with sensor noise
    depth: np.ndarray  # (H, W) float32, metres along the optical axis, noisy, whole millimetres
    intrinsics: CameraIntrinsics
    cam_pos: np.ndarray  # (3,) world
    cam_quat: np.ndarray  # (4,) w x y z, camera frame -> world
    wrenches: tuple[Wrench, Wrench]  # (left, right)
    base_pose: np.ndarray  # (3,) x, y, yaw
    hand_pos: tuple[np.ndarray, np.ndarray]  # (left, right) world positions of the hands
    object_pos: np.ndarray  # (3,) truth, for logging and evaluation only
    object_quat: np.ndarray  # (4,) truth, for logging and evaluation only
    grasping: bool  # the robot is holding a grasp (only RELEASE is available)
    depth_mm: np.ndarray  # (H, W) uint16: `depth` in whole millimetres, what perception reads
    # The noise-free render and the noise that made `rgb` and `depth` from it: what is stored.
    rgb_clean: np.ndarray  # (H, W, 3) uint8
    depth_clean_mm: np.ndarray  # (H, W) uint16 mm (atglab.images.depth_to_mm of the render)
    noise: ImageNoise
