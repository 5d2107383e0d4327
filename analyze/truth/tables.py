"""The ground truth's tables and its error (analyze.truth.ground_truth writes and reads them)."""

from __future__ import annotations

import pyarrow as pa

from atglab.errors import AtgError
from atglab.schemas import EDGE_FIELDS

GT_NODES = pa.schema(
    [
        ("aspect", pa.string()),
        ("kind", pa.string()),
        ("width_deg", pa.float64()),
        ("centre_deg", pa.float64()),
    ]
)
GT_EDGES = pa.schema(EDGE_FIELDS)
# The lift truth's probability mass of each transition on each resting face
# (analyze.truth.lift_edges).
GT_MASS = pa.schema(
    [
        ("face", pa.string()),
        ("aspect_from", pa.string()),
        ("action", pa.string()),
        ("aspect_to", pa.string()),
        ("mass", pa.float64()),
    ]
)


class TruthError(AtgError, ValueError):
    """Ground truth is missing, incomplete, or was built for another action set."""
