"""One builder of an `experiences` row (atglab.schemas.EXPERIENCES), for the collector's rollout
and the development stand-ins alike, so the columns mean the same thing wherever a log is made.

`converged` is the controller's: the control program of this action converged (for GRASP, the
grasp was valid). It is not Algorithm 1's stop test (`Learner.converged()`), which replay
recomputes from the values and needs no column.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from learn._model import Update
from learn._policy import Selection


def experience_row(
    run_id: str,
    step: int,
    selection: Selection,
    aspect_before: str,
    aspect_after: str,
    update: Update,
    sim_time: tuple[float, float],
    converged: bool,
    centre: Sequence[float] | None,
) -> dict[str, Any]:
    """The row of one executed action; `sim_time` is its (start, end) in simulated seconds."""
    return {
        "run_id": run_id,
        "step": step,
        "action": selection.action,
        "rho": [float(v) for v in np.asarray(selection.rho, float).reshape(-1)],
        "aspect_before": aspect_before,
        "aspect_after": aspect_after,
        "selection": selection.selection,
        "reward": float(update.reward),
        "value": float(update.value),
        "sim_time_start": float(sim_time[0]),
        "sim_time_end": float(sim_time[1]),
        "converged": bool(converged),
        "centre": None if centre is None else [float(v) for v in centre],
    }
