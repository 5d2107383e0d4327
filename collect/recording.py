"""Rerun recordings: one `.rrd` per committed segment of a run (design §4, docs/data.md).

Parquet is the truth and the recording only a view of it, built from a segment's rows of
experiences, frames, wrenches and poses. Every segment of a run is logged under the same
application id and recording id, so `rerun data/runs/RUN_ID/*.rrd` merges them into one recording.
This is the only module in the project that imports rerun.

Entity tree (timelines `step`, a sequence, and `sim_time`, a duration in seconds, on every entity):

    world                     right-handed, z up (static)
    world/camera              Transform3D: head camera pose, camera -> world
    world/camera/image        Pinhole (OpenGL axes: RUB), so the 3-D view draws the frustum
    world/camera/image/rgb    EncodedImage (the stored PNG, never decoded)
    world/camera/image/depth  EncodedDepthImage (16-bit PNG, millimetres)
    world/camera/image/tags   LineStrips2D: detected tag outlines
    world/robot/base          Boxes3D + world/robot/heading Arrows3D
    world/robot/hands         Points3D (left, right)
    world/robot/wrist_force   Arrows3D: observed wrist forces at the wrist sites
    world/object              Boxes3D: the cube
    wrench/{left,right}/{force,torque}   Scalars (x, y, z), every sample at its own time
    log/actions               TextLog: action, rho, aspect_before -> aspect_after
    log/transition            TextDocument: the latest transition
    atg                       GraphNodes + GraphEdges: the ATG learned so far
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import rerun as rr
import rerun.blueprint as rrb

from atglab.schemas import TABLES

APPLICATION_ID = "atg-lab"

WORLD = "world"
CAMERA = "world/camera"
IMAGE = "world/camera/image"
RGB = "world/camera/image/rgb"
DEPTH = "world/camera/image/depth"
TAGS = "world/camera/image/tags"
BASE = "world/robot/base"
HEADING = "world/robot/heading"
HANDS = "world/robot/hands"
WRIST_FORCE = "world/robot/wrist_force"
OBJECT = "world/object"
WRENCH = "wrench"
ACTION_LOG = "log/actions"
TRANSITION = "log/transition"
ATG = "atg"

# Drawing sizes. The recording cannot import collect.scene (it would pull in mujoco), so the
# geometry is repeated here; it only affects the picture, never the data.
CUBE_SIZE = 0.29  # m, collect.config CubeConfig.size default
BASE_SIZE = (0.40, 0.40, 0.16)  # m, bounding box of the chassis cylinder (radius 0.20)
HEADING_LENGTH = 0.35  # m
FORCE_SCALE = 0.01  # m per N for the wrist force arrows
IMAGE_PLANE_DISTANCE = 0.15  # m, depth of the drawn frustum
HANDS_ORDER = ("left", "right")
_TAG_COLORS = np.array(
    [[230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200], [245, 130, 48], [145, 30, 180]],
    dtype=np.uint8,
)


@dataclass(frozen=True)
class TagOutline:
    """A detected tag at `step`: `corners` are its 4 image corners (u, v) in pixels, in order."""

    step: int
    tag_id: int
    corners: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        corners = np.asarray(self.corners, dtype=float)
        if corners.shape != (4, 2):
            raise ValueError(f"TagOutline corners must be 4x2, got shape {corners.shape}")
        if not np.isfinite(corners).all():
            raise ValueError("TagOutline corners must be finite")
        if self.step < -1:
            raise ValueError(f"TagOutline step must be >= -1, got {self.step}")
        # Tuples, not an array: keeps the frozen dataclass hashable and comparable.
        object.__setattr__(self, "corners", tuple((float(u), float(v)) for u, v in corners))


@dataclass(frozen=True)
class AtgSnapshot:
    """The ATG after `step`: aspect nodes and (aspect_from, aspect_to, label) edges."""

    nodes: tuple[str, ...]
    edges: tuple[tuple[str, str, str], ...]
    step: int

    def __post_init__(self) -> None:
        nodes = tuple(str(n) for n in self.nodes)
        edges = tuple((str(a), str(b), str(label)) for a, b, label in self.edges)
        if len(set(nodes)) != len(nodes):
            raise ValueError("AtgSnapshot nodes must be unique")
        known = set(nodes)
        for a, b, _ in edges:
            if a not in known or b not in known:
                raise ValueError(f"AtgSnapshot edge {a!r} -> {b!r} names a node not in nodes")
        if self.step < -1:
            raise ValueError(f"AtgSnapshot step must be >= -1, got {self.step}")
        object.__setattr__(self, "nodes", nodes)
        object.__setattr__(self, "edges", edges)


def write_segment(
    path: Path,
    run_id: str,
    tables: dict[str, pa.Table],
    tags: list[TagOutline] | None = None,
    atg: AtgSnapshot | None = None,
    blueprint: bool = True,
) -> None:
    """Write one segment's rows (experiences, frames, wrenches, poses; any may be absent) to `path`.

    Written under a hidden temporary name in the same folder and renamed into place, so a killed
    writer never leaves a half `.rrd` under the final name.
    """
    path = Path(path)
    rows = {name: _checked(name, table, run_id) for name, table in tables.items()}
    _check_tags(tags or [], rows.get("frames"))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.tmp"
    stream = _open_stream(run_id)
    try:
        stream.save(tmp, default_blueprint=_blueprint() if blueprint else None)
        _log_all(stream, run_id, rows, tags or [], atg)
        stream.flush()
    except BaseException:
        stream.disconnect()
        tmp.unlink(missing_ok=True)
        raise
    stream.disconnect()  # closes the file sink and writes the footer
    _fsync(tmp)
    os.replace(tmp, path)
    _fsync(path.parent)


def _open_stream(run_id: str) -> rr.RecordingStream:
    # A stream of our own (never the global one), with the run id as recording id so segments
    # merge. No automatic log_time/log_tick: the only timelines are the simulation's own.
    stream = rr.RecordingStream(
        application_id=APPLICATION_ID, recording_id=run_id, send_properties=False
    )
    stream.set_log_time_enabled(False)
    stream.set_log_tick_enabled(False)
    return stream


def _log_all(
    stream: rr.RecordingStream,
    run_id: str,
    rows: dict[str, pa.Table],
    tags: list[TagOutline],
    atg: AtgSnapshot | None,
) -> None:
    stream.send_recording_name(run_id)
    _log_static(stream)
    if "frames" in rows:
        _log_frames(stream, rows["frames"], tags)
    if "poses" in rows:
        _log_poses(stream, rows["poses"])
    if "wrenches" in rows:
        _log_wrenches(stream, rows["wrenches"])
    if "experiences" in rows:
        _log_experiences(stream, rows["experiences"])
    if atg is not None:
        _log_atg(stream, atg, _sim_time_of_step(rows, atg.step))


def _checked(name: str, table: pa.Table, run_id: str) -> pa.Table:
    """The table's schema columns, sorted by (step, sim_time); rejects other runs' rows."""
    if name not in TABLES:
        raise ValueError(f"unknown table {name!r}; expected one of {sorted(TABLES)}")
    missing = [c for c in TABLES[name].names if c not in table.column_names]
    if missing:
        raise ValueError(f"table {name!r} is missing column {missing[0]!r}")
    other = set(table.column("run_id").to_pylist()) - {run_id}
    if other:
        raise ValueError(f"table {name!r} holds rows of run {sorted(other)[0]!r}, not {run_id!r}")
    time_col = "sim_time" if "sim_time" in table.column_names else "sim_time_end"
    keys = [("step", "ascending")] + (
        [(time_col, "ascending")] if time_col in table.column_names else []
    )
    return table.sort_by(keys)


def _check_tags(tags: Sequence[TagOutline], frames: pa.Table | None) -> None:
    # Outlines are drawn over the frame they were detected in; one without a frame is a caller bug.
    frame_steps = set(frames.column("step").to_pylist()) if frames is not None else set()
    for tag in tags:
        if tag.step not in frame_steps:
            raise ValueError(f"tag {tag.tag_id} at step {tag.step} has no frame in this segment")


def _set_time(stream: rr.RecordingStream, step: int, sim_time: float) -> None:
    stream.set_time("step", sequence=int(step))
    stream.set_time("sim_time", duration=float(sim_time))


def _log_static(stream: rr.RecordingStream) -> None:
    stream.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for hand in HANDS_ORDER:
        for kind, unit in (("force", "N"), ("torque", "N·m")):
            names = [f"{kind[0]}{axis} [{unit}]" for axis in "xyz"]
            stream.log(f"{WRENCH}/{hand}/{kind}", rr.SeriesLines(names=names), static=True)


def _log_frames(stream: rr.RecordingStream, frames: pa.Table, tags: Sequence[TagOutline]) -> None:
    by_step: dict[int, list[TagOutline]] = {}
    for tag in tags:
        by_step.setdefault(tag.step, []).append(tag)
    rows = frames.to_pylist()
    for i, row in enumerate(rows):
        _set_time(stream, row["step"], row["sim_time"])
        _log_camera(stream, row)
        # Outlines go with the step's last frame (the observation after the action); an empty
        # batch clears the previous step's outlines instead of leaving them on screen.
        last_of_step = i + 1 == len(rows) or rows[i + 1]["step"] != row["step"]
        if last_of_step:
            stream.log(TAGS, _outlines(by_step.get(row["step"], [])))


def _log_camera(stream: rr.RecordingStream, row: dict) -> None:
    w, x, y, z = row["cam_quat"]
    stream.log(
        CAMERA,
        rr.Transform3D(translation=row["cam_pos"], quaternion=rr.Quaternion(xyzw=[x, y, z, w])),
    )
    stream.log(
        IMAGE,
        rr.Pinhole(
            focal_length=[row["fx"], row["fy"]],
            principal_point=[row["cx"], row["cy"]],
            width=row["width"],
            height=row["height"],
            # MuJoCo cameras follow OpenGL: x right, y up, looking along -z, i.e. RUB.
            camera_xyz=rr.ViewCoordinates.RUB,
            image_plane_distance=IMAGE_PLANE_DISTANCE,
        ),
    )
    # The PNG bytes go in as they are: decoding would make a 500-step recording huge.
    stream.log(RGB, rr.EncodedImage(contents=row["rgb_png"], media_type="image/png"))
    stream.log(DEPTH, rr.EncodedDepthImage(row["depth_png"], media_type="image/png", meter=1000.0))


def _outlines(tags: Sequence[TagOutline]) -> rr.LineStrips2D:
    strips = [list(t.corners) + [t.corners[0]] for t in tags]  # closed quadrilaterals
    colors = [_TAG_COLORS[t.tag_id % len(_TAG_COLORS)] for t in tags]
    labels = [f"tag {t.tag_id}" for t in tags]
    return rr.LineStrips2D(strips, colors=colors, labels=labels, radii=1.5)


def _log_poses(stream: rr.RecordingStream, poses: pa.Table) -> None:
    for row in poses.to_pylist():
        _set_time(stream, row["step"], row["sim_time"])
        yaw = row["base_yaw"]
        centre = [row["base_x"], row["base_y"], BASE_SIZE[2] / 2]
        stream.log(
            BASE,
            rr.Boxes3D(centers=[centre], sizes=[BASE_SIZE], quaternions=[_yaw_quat(yaw)]),
        )
        heading = [HEADING_LENGTH * math.cos(yaw), HEADING_LENGTH * math.sin(yaw), 0.0]
        stream.log(HEADING, rr.Arrows3D(origins=[centre], vectors=[heading]))
        stream.log(
            HANDS,
            rr.Points3D(
                [row["hand_left_pos"], row["hand_right_pos"]], radii=0.04, labels=list(HANDS_ORDER)
            ),
        )
        w, x, y, z = row["object_quat"]
        stream.log(
            OBJECT,
            rr.Boxes3D(
                centers=[row["object_pos"]],
                sizes=[[CUBE_SIZE] * 3],
                quaternions=[rr.Quaternion(xyzw=[x, y, z, w])],
                labels=["ARcube"],
            ),
        )


def _yaw_quat(yaw: float) -> rr.Quaternion:
    return rr.Quaternion(xyzw=[0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])


def _log_wrenches(stream: rr.RecordingStream, wrenches: pa.Table) -> None:
    # Columnar: a run has many samples per action, one rr.log call each would dominate the cost.
    hands = np.asarray(wrenches.column("hand").to_pylist())
    for hand in HANDS_ORDER:
        sel = wrenches.filter(pa.array(hands == hand))
        if sel.num_rows == 0:
            continue
        indexes = [
            rr.TimeColumn("step", sequence=sel.column("step").to_numpy()),
            rr.TimeColumn("sim_time", duration=sel.column("sim_time").to_numpy()),
        ]
        for kind, cols in (("force", ("fx", "fy", "fz")), ("torque", ("tx", "ty", "tz"))):
            values = np.column_stack([sel.column(c).to_numpy() for c in cols])
            scalars = rr.Scalars.columns(scalars=values.ravel()).partition([3] * sel.num_rows)
            stream.send_columns(f"{WRENCH}/{hand}/{kind}", indexes=indexes, columns=scalars)
    _log_wrist_forces(stream, wrenches)


def _log_wrist_forces(stream: rr.RecordingStream, wrenches: pa.Table) -> None:
    # In 3-D only the observed readings, one arrow per hand: samples would flicker.
    observed = wrenches.filter(pc.equal(wrenches.column("observed"), True))
    by_time: dict[tuple[int, float], list[dict]] = {}
    for row in observed.to_pylist():
        by_time.setdefault((row["step"], row["sim_time"]), []).append(row)
    for (step, sim_time), rows in by_time.items():
        _set_time(stream, step, sim_time)
        stream.log(
            WRIST_FORCE,
            rr.Arrows3D(
                origins=[[r["px"], r["py"], r["pz"]] for r in rows],
                vectors=[[FORCE_SCALE * r[c] for c in ("fx", "fy", "fz")] for r in rows],
                labels=[r["hand"] for r in rows],
            ),
        )


def _log_experiences(stream: rr.RecordingStream, experiences: pa.Table) -> None:
    for row in experiences.to_pylist():
        _set_time(stream, row["step"], row["sim_time_end"])
        rho = ", ".join(f"{r:.3f}" for r in row["rho"] or [])
        stream.log(
            ACTION_LOG,
            rr.TextLog(
                f"step {row['step']}: {row['action']}(rho=[{rho}]) "
                f"{row['aspect_before']} -> {row['aspect_after']} "
                f"[{row['selection']}, reward {row['reward']:.3g}, value {row['value']:.3g}]",
                level="INFO",
            ),
        )
        stream.log(
            TRANSITION,
            rr.TextDocument(
                f"### step {row['step']}: {row['action']}\n\n"
                f"rho = [{rho}]\n\n"
                f"`{row['aspect_before']}` → `{row['aspect_after']}`\n\n"
                f"selection {row['selection']}, reward {row['reward']:.4g}, "
                f"value {row['value']:.4g}",
                media_type=rr.MediaType.MARKDOWN,
            ),
        )


def _sim_time_of_step(rows: dict[str, pa.Table], step: int) -> float:
    """When `step` ended: its experience's sim_time_end, else the latest time in the segment."""
    experiences = rows.get("experiences")
    if experiences is not None:
        ends = experiences.filter(pc.equal(experiences.column("step"), step))
        if ends.num_rows:
            return float(ends.column("sim_time_end")[0].as_py())
    times = [
        pc.max(t.column("sim_time")).as_py() for t in rows.values() if "sim_time" in t.column_names
    ]
    times = [t for t in times if t is not None]
    return max(times, default=0.0)


def _log_atg(stream: rr.RecordingStream, atg: AtgSnapshot, sim_time: float) -> None:
    # GraphEdges carries no labels, so each edge is drawn through a small labelled node of its
    # own (from -> label -> to); parallel edges between two aspects then stay distinguishable.
    label_ids = [f"edge-{i}" for i in range(len(atg.edges))]
    node_ids = list(atg.nodes) + label_ids
    labels = list(atg.nodes) + [label for _, _, label in atg.edges]
    radii = [12.0] * len(atg.nodes) + [3.0] * len(label_ids)
    colors = [[0, 130, 200]] * len(atg.nodes) + [[150, 150, 150]] * len(label_ids)
    pairs = []
    for (a, b, _), mid in zip(atg.edges, label_ids, strict=True):
        pairs += [(a, mid), (mid, b)]
    _set_time(stream, atg.step, sim_time)
    stream.log(
        ATG,
        rr.GraphNodes(node_ids, labels=labels, radii=radii, colors=colors, show_labels=True),
        rr.GraphEdges(pairs, graph_type=rr.GraphType.Directed),
    )


def _blueprint() -> rrb.Blueprint:
    camera = rrb.Vertical(
        rrb.Spatial2DView(
            name="head camera", origin=IMAGE, contents=["$origin/rgb", "$origin/tags"]
        ),
        rrb.Spatial2DView(name="depth", origin=IMAGE, contents=["$origin/depth"]),
    )
    world = rrb.Vertical(
        rrb.Spatial3DView(name="world", origin=WORLD),
        rrb.GraphView(name="ATG", origin=ATG),
        row_shares=[3, 2],
    )
    signals = rrb.Vertical(
        *[
            rrb.TimeSeriesView(name=f"{hand} wrist wrench", origin=f"{WRENCH}/{hand}")
            for hand in HANDS_ORDER
        ],
        rrb.TextDocumentView(name="transition", origin=TRANSITION),
        rrb.TextLogView(name="actions", origin=ACTION_LOG),
    )
    return rrb.Blueprint(rrb.Horizontal(camera, world, signals))


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
