"""Control-basis controllers as pure functions: potentials, their Jacobians, du = kappa J# dphi.

Every controller here descends a potential phi(u) over the motor variables u it owns; the caller
applies du as a velocity (base) or a position increment (arms) and runs the physics.
"""

from __future__ import annotations

import math

import numpy as np

from atglab.angles import wrap_scalar


def control_basis_step(jacobian: np.ndarray, dphi: np.ndarray, kappa: float) -> np.ndarray:
    """du = kappa * pinv(J) @ dphi, the control-basis update (paper, Control Actions)."""
    return kappa * np.linalg.pinv(jacobian) @ dphi


def clip_norm(vector: np.ndarray, limit: float) -> np.ndarray:
    norm = float(np.linalg.norm(vector))
    return vector if norm <= limit else vector * (limit / norm)


def orbit_potential(
    base: np.ndarray, centre: np.ndarray, radius: float, goal_angle: float, angle: float
) -> tuple[np.ndarray, np.ndarray]:
    """ORBIT's error dphi and Jacobian J = d(phi)/d(x, y, yaw).

    phi = (r - R, alpha - alpha*, yaw - yaw_look): radial distance to the centre estimate, the
    polar angle of the base about it (`angle` is its unwrapped value, so an orbit by theta near
    pi goes the commanded way round), and the heading error to looking at the centre.
    Returns dphi = reference - actual and J.
    """
    dx, dy = base[0] - centre[0], base[1] - centre[1]
    r2 = max(dx * dx + dy * dy, 1e-9)
    r = math.sqrt(r2)
    look = math.atan2(-dy, -dx)
    dphi = np.array([radius - r, goal_angle - angle, wrap_scalar(look - base[2])])
    d_alpha = np.array([-dy / r2, dx / r2])
    jacobian = np.array(
        [
            [dx / r, dy / r, 0.0],
            [d_alpha[0], d_alpha[1], 0.0],
            # yaw_look = alpha + pi, so d(yaw - yaw_look) = d(yaw) - d(alpha).
            [-d_alpha[0], -d_alpha[1], 1.0],
        ]
    )
    return dphi, jacobian


def pose_potential(base: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Base to a goal pose (x, y, yaw): phi = u - u*, J = I."""
    dphi = np.array([goal[0] - base[0], goal[1] - base[1], wrap_scalar(goal[2] - base[2])])
    return dphi, np.eye(3)


def gaze_pitch(camera_height: float, camera_xy: np.ndarray, target: np.ndarray) -> float:
    """Head pitch (positive down) that points the optical axis at `target`."""
    horizontal = float(np.hypot(target[0] - camera_xy[0], target[1] - camera_xy[1]))
    return math.atan2(camera_height - target[2], max(horizontal, 1e-6))
