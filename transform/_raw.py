"""Read a run's raw `frames` and `wrenches` tables back into SensorFrames, checking every row.

Which rows make a step's observation: the step's `frames` row with the latest sim_time (a step may
also hold frames taken during the action), and its `wrenches` rows with `observed` = True, one per
hand. Any problem raises DeriveError naming the table and the step.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa

from atglab.errors import AtgError
from atglab.frames import perceived_images
from atglab.parts import TableError, read_table
from transform._records import HandReading, SensorFrame

HANDS = ("left", "right")
_WRENCH_NUMBERS = ("sim_time", "fx", "fy", "fz", "tx", "ty", "tz", "px", "py", "pz")


class DeriveError(AtgError, ValueError):
    """The raw tables cannot be turned into features: the message names the table and step."""


@dataclass(frozen=True)
class RawRun:
    run_id: str
    frames: pa.Table  # one row per step (the step's observation), sorted by step
    hands: dict[int, tuple[HandReading, HandReading]]  # step -> (left, right), observed rows

    def __len__(self) -> int:
        return self.frames.num_rows

    def sensor_frames(self) -> Iterator[SensorFrame]:
        """Decode and yield the frames in step order, one at a time (images are large)."""
        columns = {name: self.frames.column(name) for name in self.frames.column_names}
        for i in range(self.frames.num_rows):
            step = columns["step"][i].as_py()
            width, height = columns["width"][i].as_py(), columns["height"][i].as_py()
            if width is None or height is None:
                raise DeriveError(f"frames step {step}: width or height is missing")
            try:
                # The stored clean render plus its seeded noise: what perception saw online.
                row = {name: column[i].as_py() for name, column in columns.items()}
                rgb, depth = perceived_images(row)
            except ValueError as exc:
                raise DeriveError(f"frames step {step}: {exc}") from exc
            left, right = self.hands[step]
            try:
                yield SensorFrame(
                    step=step,
                    sim_time=columns["sim_time"][i].as_py(),
                    rgb=rgb,
                    depth_mm=depth,
                    fx=columns["fx"][i].as_py(),
                    fy=columns["fy"][i].as_py(),
                    cx=columns["cx"][i].as_py(),
                    cy=columns["cy"][i].as_py(),
                    cam_pos=columns["cam_pos"][i].as_py(),
                    cam_quat=columns["cam_quat"][i].as_py(),
                    left=left,
                    right=right,
                )
            except (TypeError, ValueError) as exc:
                raise DeriveError(f"frames step {step}: {exc}") from exc


def read_raw_run(run_dir: Path) -> RawRun:
    """Load and check the raw tables (everything but the image payloads, checked when decoded)."""
    return raw_run_from_tables(_read(run_dir, "frames"), _read(run_dir, "wrenches"))


def raw_run_from_tables(frames: pa.Table, wrenches: pa.Table) -> RawRun:
    """Check `frames` and `wrenches` rows (a whole run, or whole steps of it such as one
    committed segment, which lets a reader stream a long run segment by segment)."""
    run_ids = set(frames.column("run_id").to_pylist())
    if len(run_ids) != 1:
        raise DeriveError(f"frames: expected one run_id, found {sorted(map(str, run_ids))}")
    frames = _one_frame_per_step(frames)
    hands = _observed_hands(wrenches)
    for step in frames.column("step").to_pylist():
        if step not in hands:
            raise DeriveError(f"wrenches step {step}: no observed reading for the step's frame")
    extra = sorted(set(hands) - set(frames.column("step").to_pylist()))
    if extra:
        raise DeriveError(f"wrenches step {extra[0]}: observed reading without a frame")
    return RawRun(next(iter(run_ids)), frames, hands)


def _read(run_dir: Path, table: str) -> pa.Table:
    try:
        return read_table(run_dir, table)
    except TableError as exc:
        raise DeriveError(f"{table}: {exc}") from exc


def _one_frame_per_step(frames: pa.Table) -> pa.Table:
    steps = frames.column("step").to_pylist()
    times = frames.column("sim_time").to_pylist()
    latest: dict[int, int] = {}
    for i, (step, sim_time) in enumerate(zip(steps, times, strict=True)):
        if step is None or sim_time is None or not math.isfinite(sim_time):
            raise DeriveError(f"frames step {step}: missing step or non-finite sim_time")
        j = latest.get(step)
        if j is not None and times[j] == sim_time:
            raise DeriveError(f"frames step {step}: two frames at sim_time {sim_time}")
        if j is None or sim_time > times[j]:
            latest[step] = i
    return frames.take([latest[s] for s in sorted(latest)])


def _observed_hands(wrenches: pa.Table) -> dict[int, tuple[HandReading, HandReading]]:
    data = wrenches.to_pydict()
    readings: dict[int, dict[str, HandReading]] = {}
    for i, step in enumerate(data["step"]):
        hand = data["hand"][i]
        if hand not in HANDS:
            raise DeriveError(f"wrenches step {step}: hand must be left or right, got {hand!r}")
        for name in _WRENCH_NUMBERS:
            value = data[name][i]
            if value is None or not math.isfinite(value):
                raise DeriveError(f"wrenches step {step} ({hand}): {name} is {value}")
        if not data["observed"][i]:
            continue  # a sample during the action: not part of the step's observation
        if hand in readings.setdefault(step, {}):
            raise DeriveError(f"wrenches step {step} ({hand}): two observed readings")
        readings[step][hand] = HandReading(
            force=np.asarray([data["fx"][i], data["fy"][i], data["fz"][i]]),
            position=np.asarray([data["px"][i], data["py"][i], data["pz"][i]]),
        )
    out = {}
    for step, by_hand in readings.items():
        missing = [h for h in HANDS if h not in by_hand]
        if missing:
            raise DeriveError(
                f"wrenches step {step}: no observed reading for the {missing[0]} hand"
            )
        out[step] = (by_hand["left"], by_hand["right"])
    return out
