"""Angles on the circle: one home for wrapping and circular means, used by every stage.

ORBIT's parameter, headings and bearings are angles; every stage wraps them the same way, to the
half-open interval [-pi, pi).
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
