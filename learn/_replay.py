"""Replay: validate an experiences table and rebuild the ATG and value trace from it alone.

Pure functions over pyarrow tables; the disk side is in _run. Validation finds the first bad row
and names it with its column, so a broken log fails with one line instead of a traceback.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from atglab.errors import AtgError
from atglab.schemas import ACTIONS, EXPERIENCES, SELECTIONS
from learn._actions import action_spaces
from learn._config import LearnerConfig
from learn._model import Model

_REQUIRED = ("run_id", "step", "action", "rho", "aspect_before", "aspect_after", "selection")
_RHO_DIMS = {name: space.dim for name, space in action_spaces().items()}


class ReplayError(AtgError, ValueError):
    """An experiences table that cannot be replayed; the message names the row and column."""


class ReplayMismatch(ReplayError):
    """Replay ran, but its rewards or values differ from the ones logged with the run."""


@dataclass(frozen=True)
class ExperienceLog:
    """A validated experiences table as plain Python columns (rows are steps 0..n-1)."""

    run_id: str
    action: list[str]
    aspect_before: list[str]
    aspect_after: list[str]
    selection: list[str]
    reward: list[float | None]
    value: list[float | None]
    rho_offsets: np.ndarray
    rho_values: np.ndarray

    @property
    def n(self) -> int:
        return len(self.action)

    def rho(self, i: int) -> np.ndarray:
        return self.rho_values[self.rho_offsets[i] : self.rho_offsets[i + 1]]


def _fail(row: int, column: str, what: str) -> ReplayError:
    return ReplayError(f"experiences row {row}: column '{column}': {what}")


def _first(mask: np.ndarray) -> int | None:
    hits = np.flatnonzero(mask)
    return int(hits[0]) if hits.size else None


def validate(table: pa.Table) -> ExperienceLog:
    """Check `table` against the experiences contract; raise ReplayError on the first problem."""
    for field in EXPERIENCES:
        if field.name not in table.column_names:
            raise ReplayError(f"experiences: missing column '{field.name}'")
        got = table.schema.field(field.name).type
        if got != field.type:
            raise ReplayError(
                f"experiences: column '{field.name}' has type {got}, expected {field.type}"
            )
    if table.num_rows == 0:
        raise ReplayError("experiences: table has no rows")
    table = table.combine_chunks()
    for name in _REQUIRED:
        row = _first(table.column(name).is_null().to_numpy(zero_copy_only=False))
        if row is not None:
            raise _fail(row, name, "is null")

    run_id = table.column("run_id")[0].as_py()
    row = _first(pc.not_equal(table.column("run_id"), run_id).to_numpy(zero_copy_only=False))
    if row is not None:
        other = table.column("run_id")[row].as_py()
        raise _fail(row, "run_id", f"{other!r} differs from row 0's {run_id!r}")

    steps = table.column("step").to_numpy()
    row = _first(steps != np.arange(len(steps)))
    if row is not None:
        raise _fail(row, "step", f"expected {row} (steps are 0..n-1, contiguous), got {steps[row]}")

    for column, known in (("action", ACTIONS), ("selection", SELECTIONS)):
        ok = pc.is_in(table.column(column), value_set=pa.array(known))
        ok = ok.to_numpy(zero_copy_only=False)
        row = _first(~ok)
        if row is not None:
            value = table.column(column)[row].as_py()
            raise _fail(row, column, f"unknown {column} {value!r}; known: {', '.join(known)}")
    action = table.column("action").to_pylist()

    rho = table.column("rho").chunk(0)
    lengths = pc.list_value_length(rho).to_numpy()
    wanted = np.array([_RHO_DIMS[a] for a in action])
    row = _first(lengths != wanted)
    if row is not None:
        raise _fail(row, "rho", f"{action[row]} takes {wanted[row]} values, got {lengths[row]}")
    offsets = rho.offsets.to_numpy() - rho.offsets[0].as_py()
    flat = rho.flatten().to_numpy(zero_copy_only=False).astype(float)  # nulls become nan
    bad = _first(~np.isfinite(flat))
    if bad is not None:
        row = int(np.searchsorted(offsets, bad, side="right") - 1)
        raise _fail(row, "rho", f"non-finite value {flat[bad]}")

    return ExperienceLog(
        run_id=run_id,
        action=action,
        aspect_before=table.column("aspect_before").to_pylist(),
        aspect_after=table.column("aspect_after").to_pylist(),
        selection=table.column("selection").to_pylist(),
        reward=table.column("reward").to_pylist(),
        value=table.column("value").to_pylist(),
        rho_offsets=offsets,
        rho_values=flat,
    )


@dataclass(frozen=True)
class Replay:
    """The rebuilt model and, per step, the reward and updated value of that step's edge."""

    model: Model
    log: ExperienceLog
    rewards: np.ndarray
    values: np.ndarray


def replay(log: ExperienceLog, reward: str, config: LearnerConfig) -> Replay:
    """Feed every experience, in step order, through `Model.update` (the online code path)."""
    model = Model(config, reward)
    rewards = np.empty(log.n)
    values = np.empty(log.n)
    for i in range(log.n):
        out = model.update(log.aspect_before[i], log.action[i], log.rho(i), log.aspect_after[i], i)
        rewards[i] = out.reward
        values[i] = out.value
    return Replay(model, log, rewards, values)


def verify(result: Replay) -> str | None:
    """None if the logged reward and value columns equal the replayed ones exactly, else why."""
    log = result.log
    for i in range(log.n):
        for column, logged, replayed in (
            ("reward", log.reward[i], result.rewards[i]),
            ("value", log.value[i], result.values[i]),
        ):
            if logged != replayed:
                return str(_fail(i, column, f"logged {logged}, replayed {replayed}"))
    return None
