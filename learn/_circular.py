"""Circular statistics for ORBIT's theta: wrapping, mean resultant, angular variance.

ORBIT's parameter is an angle, so a transition reached with theta near +pi and near -pi is one
cluster whose mean is near +/-pi, not two clusters whose arithmetic mean is near 0.

The spread we use is the *angular variance* V = 2 (1 - R), R the mean resultant length (Mardia &
Jupp 2000, eq. 2.3.14). For concentrated data V equals the linear variance of the wrapped
deviations to first order (1 - cos d ~ d^2 / 2), it is bounded (so a flat sample cannot give an
infinite "variance" as -2 ln R would), and it only needs the running sums of cos and sin, which
makes the incremental update exact and O(1). Like the Euclidean sample covariance it gets the
Bessel factor n / (n - 1), so both reduce to the same thing for tight clusters.
"""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi


def wrap(angle: np.ndarray | float) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    out = np.mod(np.asarray(angle, dtype=float) + math.pi, TWO_PI) - math.pi
    # np.mod can return exactly 2 pi for a tiny negative argument; keep the interval half-open.
    return np.where(out >= math.pi, out - TWO_PI, out)


def wrap_scalar(angle: float) -> float:
    """`wrap` for one float, without the numpy call overhead (hot path of replay)."""
    out = math.fmod(angle + math.pi, TWO_PI)
    if out < 0.0:
        out += TWO_PI
    out -= math.pi
    return out - TWO_PI if out >= math.pi else out


def circular_difference(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    """a - b on the circle, in [-pi, pi)."""
    return wrap(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))


def circular_mean(angles: np.ndarray) -> float:
    """Direction of the mean resultant vector, in [-pi, pi); 0 when the resultant vanishes."""
    angles = np.asarray(angles, dtype=float)
    return float(wrap(math.atan2(np.sin(angles).sum(), np.cos(angles).sum())))


def angular_variance(angles: np.ndarray) -> float:
    """2 (1 - R) n / (n - 1) for n >= 2 angles (see the module docstring)."""
    angles = np.asarray(angles, dtype=float)
    n = angles.size
    if n < 2:
        raise ValueError("angular variance needs at least 2 angles")
    r = math.hypot(np.cos(angles).sum(), np.sin(angles).sum()) / n
    return 2.0 * (1.0 - r) * n / (n - 1)
