"""Control-basis controllers as pure functions: potentials, their Jacobians, du = kappa J# dphi.

Every controller here descends a potential phi(u) over the motor variables u it owns; the caller
applies du as a velocity (base) or a position increment (arms) and runs the physics.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from atglab.angles import wrap_scalar


def control_basis_step(jacobian: np.ndarray, dphi: np.ndarray, kappa: float) -> np.ndarray:
    """du = kappa * pinv(J) @ dphi, the control-basis update (paper, Control Actions).

    Every Jacobian here is 3x3 and, away from a singularity, pinv(J) = inv(J): Cramer's rule on
    plain floats gives the same update (to rounding) at a small fraction of the cost of pinv's
    SVD, which ran at every physics step and was the control loop's largest cost. A (nearly)
    singular J, or any other shape, goes through pinv.
    """
    return np.array(control_basis_floats(jacobian, dphi, kappa))


def control_basis_floats(jacobian: np.ndarray, dphi: np.ndarray, kappa: float) -> list[float]:
    """`control_basis_step` as a list of floats (the arms' loop wants floats, at every physics
    step of a grasp, so it skips the array in between)."""
    if jacobian.shape == (3, 3):
        du = _solve3(jacobian.tolist(), dphi.tolist())
        if du is not None:
            return [d * kappa for d in du]  # float64 products, as the array's were
    return (kappa * np.linalg.pinv(jacobian) @ dphi).tolist()


def _solve3(a: list[list[float]], b: list[float]) -> tuple[float, float, float] | None:
    """x with a x = b for a 3x3 `a`, or None when `a` is too close to singular."""
    (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = a
    m0, m1, m2 = b1 * c2 - b2 * c1, b2 * c0 - b0 * c2, b0 * c1 - b1 * c0  # cofactors, row 0
    det = a0 * m0 + a1 * m1 + a2 * m2
    scale = max(abs(a0), abs(a1), abs(a2), abs(b0), abs(b1), abs(b2), abs(c0), abs(c1), abs(c2))
    if not abs(det) > 1e-12 * scale**3:  # also catches NaN
        return None
    y0, y1, y2 = b
    x0 = y0 * m0 + y1 * (a2 * c1 - a1 * c2) + y2 * (a1 * b2 - a2 * b1)
    x1 = y0 * m1 + y1 * (a0 * c2 - a2 * c0) + y2 * (a2 * b0 - a0 * b2)
    x2 = y0 * m2 + y1 * (a1 * c0 - a0 * c1) + y2 * (a0 * b1 - a1 * b0)
    return x0 / det, x1 / det, x2 / det


def clip_norm(vector: np.ndarray, limit: float) -> np.ndarray:
    norm = math.hypot(*vector.tolist())  # a 2- or 3-vector: cheaper than np.linalg.norm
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


_IDENTITY = np.eye(3)
_IDENTITY.flags.writeable = False


def pose_potential(base: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Base to a goal pose (x, y, yaw): phi = u - u*, J = I."""
    dphi = np.array([goal[0] - base[0], goal[1] - base[1], wrap_scalar(goal[2] - base[2])])
    return dphi, _IDENTITY


def gaze_pitch(
    camera_height: float, camera_xy: np.ndarray | Sequence[float], target: np.ndarray
) -> float:
    """Head pitch (positive down) that points the optical axis at `target`."""
    horizontal = math.hypot(target[0] - camera_xy[0], target[1] - camera_xy[1])
    return math.atan2(camera_height - target[2], max(horizontal, 1e-6))
