"""Rerun recordings: one `.rrd` per committed segment of a run (design §4, docs/data.md).

Parquet is the truth and the recording only a view of it, built from a segment's rows of
experiences, frames, wrenches and poses, and the learner's graph after each of its steps. Every
segment of a run is logged under the same application id and recording id, so
`rerun data/runs/RUN_ID/*.rrd` merges them into one recording; the first segment alone carries
the default blueprint (a layout sent once per run, collect/blueprint.py). Where each thing is
logged is in collect/entities.py; what it shows of the ATG is computed in collect/_atg_view.py.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from datetime import timedelta
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import rerun as rr

from atglab.parts import write_bytes_atomic
from atglab.schemas import TABLES
from collect import _atg_view
from collect._atg_view import AtgEdge, AtgSnapshot
from collect.blueprint import default_blueprint
from collect.camera_views import TagOutline, encode_jpeg, view_jpeg
from collect.entities import (
    ACTION_LOG,
    ASPECT,
    ATG,
    ATG_DRAWN,
    BASE,
    CAMERA,
    DEPTH,
    HANDS,
    HANDS_ORDER,
    HEADING,
    IMAGE,
    OBJECT,
    Q_VALUES,
    RGB,
    TAGS,
    TRANSITION,
    WORLD,
    WRENCH,
    WRENCH_KINDS,
    WRIST_FORCE,
)

__all__ = ["AtgEdge", "AtgSnapshot", "TagOutline", "view_jpeg", "write_segment"]

APPLICATION_ID = "atg-lab"
_NEVER = timedelta(days=1)  # a flush tick no segment write lasts

# Drawing sizes. The recording cannot import collect.scene (it would pull in mujoco), so the
# geometry is repeated here; it only affects the picture, never the data.
CUBE_SIZE = 0.29  # m, collect.config CubeConfig.size default
BASE_SIZE = (0.40, 0.40, 0.16)  # m, bounding box of the chassis cylinder (radius 0.20)
HEADING_LENGTH = 0.35  # m
FORCE_SCALE = 0.01  # m per N for the wrist force arrows
IMAGE_PLANE_DISTANCE = 0.15  # m, depth of the drawn frustum
_AXIS_COLORS = [[230, 70, 70], [80, 200, 80], [80, 140, 255]]  # x, y, z alike in every plot
_TAG_COLORS = np.array(
    [[230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200], [245, 130, 48], [145, 30, 180]],
    dtype=np.uint8,
)


def write_segment(
    path: Path,
    run_id: str,
    tables: dict[str, pa.Table],
    tags: list[TagOutline] | None = None,
    atg: Sequence[AtgSnapshot] = (),
    blueprint: bool = True,
    jpegs: Sequence[bytes] | None = None,
) -> None:
    """Write one segment's rows (experiences, frames, wrenches, poses; any may be absent) to `path`.

    `atg` holds the graph after each step of the segment (or fewer); `blueprint` is for the
    run's first segment only, so that a run carries its layout once. `jpegs`, one per frames
    row, are `view_jpeg` of each frame's clean render when the caller has them; else they are
    made from the stored PNGs (the same bytes).

    Built in memory, then written under a hidden temporary name in the same folder, fsynced and
    renamed into place (atglab.parts.write_bytes_atomic), so a killed writer never leaves a half
    `.rrd` under the final name, and a full disk is an OSError naming the file (Rerun's own file
    sink only logs a failed write, and can wait for ever on it).
    """
    path = Path(path)
    rows = {name: _checked(name, table, run_id) for name, table in tables.items()}
    _check_tags(tags or [], rows.get("frames"))
    stream = _open_stream(run_id)
    memory = stream.memory_recording()
    try:
        if blueprint:
            stream.send_blueprint(default_blueprint(), make_active=False, make_default=True)
        _log_all(stream, run_id, rows, tags or [], atg, jpegs)
        stream.flush()
        data = memory.drain_as_bytes()
    finally:
        stream.disconnect()
    write_bytes_atomic(path, data)


def _open_stream(run_id: str) -> rr.RecordingStream:
    # A stream of our own (never the global one), with the run id as recording id so segments
    # merge. No automatic log_time/log_tick: the only timelines are the simulation's own.
    stream = rr.RecordingStream(
        application_id=APPLICATION_ID,
        recording_id=run_id,
        send_properties=False,
        # Chunks cut by size only, never by Rerun's 200 ms flush tick: how the rows of a segment
        # fall into chunks then depends on what was logged, not on how busy the machine was.
        batcher_config=rr.ChunkBatcherConfig(flush_tick=_NEVER),
    )
    stream.set_log_time_enabled(False)
    stream.set_log_tick_enabled(False)
    return stream


def _log_all(
    stream: rr.RecordingStream,
    run_id: str,
    rows: dict[str, pa.Table],
    tags: list[TagOutline],
    atg: Sequence[AtgSnapshot],
    jpegs: Sequence[bytes] | None = None,
) -> None:
    stream.send_recording_name(run_id)
    _log_static(stream)
    if "frames" in rows:
        _log_frames(stream, rows["frames"], tags, jpegs)
    if "poses" in rows:
        _log_poses(stream, rows["poses"])
    if "wrenches" in rows:
        _log_wrenches(stream, rows["wrenches"])
    if "experiences" in rows:
        _log_experiences(stream, rows["experiences"])
    for snapshot in atg:
        _log_atg(stream, snapshot, _sim_time_of_step(rows, snapshot.step))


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
        for kind, cols, unit in WRENCH_KINDS:
            names = [f"{c} ({unit})" for c in cols]
            stream.log(
                f"{WRENCH}/{hand}/{kind}",
                rr.SeriesLines(names=names, colors=_AXIS_COLORS),
                static=True,
            )


def _log_frames(
    stream: rr.RecordingStream,
    frames: pa.Table,
    tags: Sequence[TagOutline],
    jpegs: Sequence[bytes] | None = None,
) -> None:
    by_step: dict[int, list[TagOutline]] = {}
    for tag in tags:
        by_step.setdefault(tag.step, []).append(tag)
    rows = frames.to_pylist()
    if jpegs is not None and len(jpegs) != len(rows):
        raise ValueError(f"{len(jpegs)} camera JPEGs for {len(rows)} frames rows")
    for i, row in enumerate(rows):
        _set_time(stream, row["step"], row["sim_time"])
        _log_camera(stream, row, None if jpegs is None else jpegs[i])
        # Outlines go with the step's last frame (the observation after the action); an empty
        # batch clears the previous step's outlines instead of leaving them on screen.
        last_of_step = i + 1 == len(rows) or rows[i + 1]["step"] != row["step"]
        if last_of_step:
            stream.log(TAGS, _outlines(by_step.get(row["step"], [])))


def _log_camera(stream: rr.RecordingStream, row: dict, jpeg: bytes | None = None) -> None:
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
    # Encoded images only (raw pixels would make a 500-step recording huge); the RGB as a JPEG,
    # about 0.35x the bytes of the lossless PNG, which is all a viewer needs (docs/data.md).
    jpeg = _jpeg(row["rgb_png"]) if jpeg is None else jpeg
    stream.log(RGB, rr.EncodedImage(contents=jpeg, media_type="image/jpeg"))
    stream.log(DEPTH, rr.EncodedDepthImage(row["depth_png"], media_type="image/png", meter=1000.0))


def _jpeg(png: bytes) -> bytes:
    bgr = cv2.imdecode(np.frombuffer(png, dtype=np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError("frames rgb_png is not decodable")
    return encode_jpeg(bgr)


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
    # Every sample goes on `sim_time` alone: on `step` the ~15 samples of an action would share
    # one x and draw a vertical comb. The `step` timeline gets one sample per action instead.
    hands = np.asarray(wrenches.column("hand").to_pylist())
    for hand in HANDS_ORDER:
        sel = wrenches.filter(pa.array(hands == hand))
        if sel.num_rows == 0:
            continue
        steps = sel.column("step").to_numpy()
        times = sel.column("sim_time").to_numpy()
        for kind, cols, _ in WRENCH_KINDS:
            values = np.column_stack([sel.column(c).to_numpy() for c in cols])
            entity = f"{WRENCH}/{hand}/{kind}"
            scalars = rr.Scalars.columns(scalars=values.ravel()).partition([3] * sel.num_rows)
            stream.send_columns(
                entity, indexes=[rr.TimeColumn("sim_time", duration=times)], columns=scalars
            )
            peaks = _peak_per_step(steps, values)
            if len(peaks):
                stream.send_columns(
                    entity,
                    indexes=[
                        rr.TimeColumn("step", sequence=steps[peaks]),
                        rr.TimeColumn("sim_time", duration=times[peaks]),
                    ],
                    columns=rr.Scalars.columns(scalars=values[peaks].ravel()).partition(
                        [3] * len(peaks)
                    ),
                )
    _log_wrist_forces(stream, wrenches)


def _peak_per_step(steps: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Row index of the sample of largest norm within each action's samples (steps >= 0).

    The initial observation (step -1) is left out: it is no action, and it would start the
    plot's axis at #-1. The peak shows a contact even when the action ended without one (a
    failed grasp retreats, so its last sample reads zero)."""
    norms = np.linalg.norm(values, axis=1)
    out = []
    for step in np.unique(steps):
        if step < 0:
            continue
        idx = np.flatnonzero(steps == step)
        out.append(idx[np.argmax(norms[idx])])
    return np.asarray(out, dtype=np.int64)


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
    short = _atg_view.short_label
    for row in experiences.to_pylist():
        _set_time(stream, row["step"], row["sim_time_end"])
        rho = _atg_view.mean_text(row["action"], row["rho"] or [])
        rho_short = _atg_view.mean_text(row["action"], row["rho"] or [], short=True)
        # Short aspect labels ('3 0 4' for 'ARtag:3 ARtag:0 ARtag:4'), so a row fits its view;
        # the transition document below has the full names.
        stream.log(
            ACTION_LOG,
            rr.TextLog(
                f"{row['action']} {rho_short}: {short(row['aspect_before'])} → "
                f"{short(row['aspect_after'])}  ({row['selection']}, r {row['reward']:.3g}, "
                f"f {row['value']:.3g})",
                level="INFO",
            ),
        )
        stream.log(
            TRANSITION,
            rr.TextDocument(
                f"### step {row['step']}: {row['action']} {rho}\n\n"
                f"`{row['aspect_before']}`\n\n→ `{row['aspect_after']}`\n\n"
                f"selected by {row['selection']}; reward {row['reward']:.4g}; "
                f"f(s, a, s') {row['value']:.4g}",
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
    # One node per aspect at a fixed place (the graph view pins nodes that have positions) and
    # one plain directed edge per (s, a, s'); the graph view draws parallel and self edges as
    # arcs. Rerun's GraphEdges carry no colour or width, so counts and values are in the aspect
    # table and the value image next to the graph.
    positions = _atg_view.layout(atg.nodes)
    colors = [
        [255, 200, 0]
        if node == atg.current
        else ([240, 130, 50] if "|" in node else [60, 150, 230])
        for node in atg.nodes
    ]
    _set_time(stream, atg.step, sim_time)
    stream.log(
        ATG,
        rr.GraphNodes(
            list(atg.nodes),
            positions=[positions[n] for n in atg.nodes],
            labels=[_atg_view.short_label(n) for n in atg.nodes],
            colors=colors,
            show_labels=True,  # drawn as labelled boxes; visits are in the aspect table
        ),
        rr.GraphEdges(
            [(e.aspect_from, e.aspect_to) for e in atg.edges], graph_type=rr.GraphType.Directed
        ),
    )
    _log_atg_drawn(stream, atg, positions, colors)
    stream.log(ASPECT, rr.TextDocument(_atg_view.edge_table(atg), media_type=rr.MediaType.MARKDOWN))
    stream.log(
        Q_VALUES, rr.EncodedImage(contents=_atg_view.q_matrix_png(atg), media_type="image/png")
    )


def _log_atg_drawn(
    stream: rr.RecordingStream, atg: AtgSnapshot, positions: dict, colors: list
) -> None:
    drawing = _atg_view.edge_drawing(atg)
    stream.log(
        f"{ATG_DRAWN}/edges",
        rr.Arrows2D(
            origins=drawing.origins,
            vectors=drawing.vectors,
            radii=drawing.arrow_radii,
            colors=drawing.arrow_colors,
        ),
    )
    stream.log(
        f"{ATG_DRAWN}/loops",
        rr.LineStrips2D(drawing.loops, radii=drawing.loop_radii, colors=drawing.loop_colors),
    )
    stream.log(
        f"{ATG_DRAWN}/nodes",
        rr.Points2D(
            [positions[n] for n in atg.nodes],
            radii=_atg_view.NODE_RADIUS * 0.6,
            colors=colors,
            labels=[_atg_view.short_label(n) for n in atg.nodes],
            show_labels=True,
            draw_order=50.0,  # over the arrows
        ),
    )
    places = _atg_view.ring_label_places(atg.nodes)
    if len(places) > 1:  # the object has been turned: name each face's circle
        stream.log(
            f"{ATG_DRAWN}/faces",
            rr.Points2D(
                list(places.values()),
                radii=1.0,
                colors=[[150, 150, 150]],
                labels=[f"tag {top} on top" for top in places],
                show_labels=True,
            ),
        )
