"""Percepts -> the `features` and `aspects` tables (schemas in atglab.schemas).

The collector (online) and `python -m transform` (offline) both build their tables here.
One `features` row per feature present at a step; one `aspects` row per step.
"""

from __future__ import annotations

from collections.abc import Sequence

import pyarrow as pa

from atglab.schemas import ASPECTS, FEATURES
from transform._records import Percept


def feature_columns(percepts: Sequence[Percept], run_id: str) -> dict[str, list]:
    columns: dict[str, list] = {name: [] for name in FEATURES.names}
    for percept in percepts:
        for feature in percept.features:
            columns["run_id"].append(run_id)
            columns["step"].append(percept.step)
            columns["feature_id"].append(feature.feature_id)
            columns["type"].append(feature.type)
            columns["value"].append(feature.value)
            columns["u"].append(feature.u)
            columns["v"].append(feature.v)
            columns["mu"].append([float(x) for x in feature.mu])
            columns["sigma"].append([float(x) for x in feature.sigma.reshape(9)])  # row-major
    return columns


def aspect_columns(percepts: Sequence[Percept], run_id: str) -> dict[str, list]:
    return {
        "run_id": [run_id] * len(percepts),
        "step": [p.step for p in percepts],
        "aspect": [p.aspect for p in percepts],
        "feature_ids": [list(p.feature_ids) for p in percepts],
    }


def percept_tables(percepts: Sequence[Percept], run_id: str) -> dict[str, pa.Table]:
    """{"features": ..., "aspects": ...} as Arrow tables with the declared schemas."""
    return {
        "features": pa.Table.from_pydict(feature_columns(percepts, run_id), schema=FEATURES),
        "aspects": pa.Table.from_pydict(aspect_columns(percepts, run_id), schema=ASPECTS),
    }
