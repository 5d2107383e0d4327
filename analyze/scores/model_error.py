"""Model error (paper, Results): how far a learned ATG's ORBIT edge means are from ground truth.

The mean, over ground-truth edges (s, s'), of the absolute circular difference between the learned
and the true mean theta, in radians; an edge the learner never discovered counts as pi, the largest
possible error. Learned edges absent from the truth are ignored, as in the paper.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from atglab.angles import circular_difference

Edge = tuple[str, str]  # (aspect_from, aspect_to) of an ORBIT transition


def model_error(learned: Mapping[Edge, float], truth: Mapping[Edge, float]) -> float:
    """Mean |circular difference| of edge means over `truth`, pi per undiscovered edge."""
    if not truth:
        raise ValueError("model_error needs at least one ground-truth edge")
    keys = list(truth)
    true = np.array([truth[k] for k in keys], dtype=float)
    got = np.array([learned.get(k, np.nan) for k in keys], dtype=float)
    error = np.abs(circular_difference(got, true))  # the circular distance, in [0, pi]
    return float(np.where(np.isnan(got), math.pi, error).mean())
