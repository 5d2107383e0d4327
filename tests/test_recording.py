"""Rerun segments: what write_segment logs, read back with rerun's own RRD reader."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from atglab.schemas import TABLES
from collect import entities, recording
from collect.recorder import RecordingWriter
from collect.recording import AtgEdge, AtgSnapshot, TagOutline, write_segment

RUN = "run-test"
W, H = 64, 48


def _png(image: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", image)
    assert ok
    return buf.tobytes()


def _frames(steps: list[int]) -> pa.Table:
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[10:30, 20:40] = (255, 255, 255)
    depth = np.full((H, W), 1500, np.uint16)  # 1.5 m
    n = len(steps)
    return pa.Table.from_pydict(
        {
            "run_id": [RUN] * n,
            "step": steps,
            "sim_time": [1.0 + s for s in steps],
            "rgb_png": [_png(rgb)] * n,
            "depth_png": [_png(depth)] * n,
            "width": [W] * n,
            "height": [H] * n,
            "fx": [50.0] * n,
            "fy": [50.0] * n,
            "cx": [W / 2] * n,
            "cy": [H / 2] * n,
            "cam_pos": [[0.0, 0.0, 1.2]] * n,
            "cam_quat": [[1.0, 0.0, 0.0, 0.0]] * n,
            "noise_seed": [0] * n,
            "noise_index": [s + 1 for s in steps],
            "pixel_noise": [2.0] * n,
            "depth_noise_a": [0.001] * n,
            "depth_noise_b": [0.0025] * n,
        },
        schema=TABLES["frames"],
    )


def _wrenches(steps: list[int], samples: int = 4) -> pa.Table:
    rows = []
    for s in steps:
        for i in range(samples):
            for hand in ("left", "right"):
                rows.append(
                    {
                        "run_id": RUN,
                        "step": s,
                        "sim_time": 1.0 + s + i / samples,
                        "hand": hand,
                        **{c: float(i) for c in ("fx", "fy", "fz", "tx", "ty", "tz")},
                        **{c: 0.5 for c in ("px", "py", "pz")},
                        "observed": i == samples - 1,
                    }
                )
    return pa.Table.from_pylist(rows, schema=TABLES["wrenches"])


def _poses(steps: list[int]) -> pa.Table:
    n = len(steps)
    return pa.Table.from_pydict(
        {
            "run_id": [RUN] * n,
            "step": steps,
            "sim_time": [1.0 + s for s in steps],
            "base_x": [0.1 * s for s in steps],
            "base_y": [0.0] * n,
            "base_yaw": [0.3] * n,
            "object_pos": [[1.0, 0.0, 0.145]] * n,
            "object_quat": [[1.0, 0.0, 0.0, 0.0]] * n,
            "hand_left_pos": [[0.3, 0.2, 0.6]] * n,
            "hand_right_pos": [[0.3, -0.2, 0.6]] * n,
        },
        schema=TABLES["poses"],
    )


def _experiences(steps: list[int]) -> pa.Table:
    n = len(steps)
    return pa.Table.from_pydict(
        {
            "run_id": [RUN] * n,
            "step": steps,
            "action": ["ORBIT"] * n,
            "rho": [[0.785]] * n,
            "aspect_before": [f"a{s}" for s in steps],
            "aspect_after": [f"a{s + 1}" for s in steps],
            "selection": ["coverage"] * n,
            "reward": [1.0] * n,
            "value": [0.5] * n,
            "sim_time_start": [float(s) for s in steps],
            "sim_time_end": [s + 1.0 for s in steps],
            "converged": [False] * n,
            "centre": [[1.0, 0.0, 0.145]] * n,
        },
        schema=TABLES["experiences"],
    )


def _segment(actions: list[int], with_initial: bool) -> dict[str, pa.Table]:
    sensed = ([-1] if with_initial else []) + actions
    return {
        "experiences": _experiences(actions),
        "frames": _frames(sensed),
        "wrenches": _wrenches(sensed),
        "poses": _poses(sensed),
    }


def _corners(u: float) -> np.ndarray:
    return np.array([[u, 10], [u + 10, 10], [u + 10, 20], [u, 20]], dtype=float)


def _write(path: Path, actions: list[int], with_initial: bool = True, write=write_segment) -> None:
    tags = [TagOutline(step=actions[0], tag_id=3, corners=_corners(5.0))]
    edge = AtgEdge("a0", "ORBIT", "a1", n=1, mu=(0.79,), value=0.5)
    atg = [
        AtgSnapshot(step=s, nodes=("a0", "a1"), edges=(edge,), visits=(1, 0), current="a1")
        for s in actions
    ]
    write(path, RUN, _segment(actions, with_initial), tags=tags, atg=atg)


def _chunks(path: Path) -> list:
    return list(rr.chunk.RrdReader(path).stream())


def test_segment_holds_every_view_on_both_timelines(tmp_path: Path) -> None:
    path = tmp_path / "recording-00000.rrd"
    _write(path, [0, 1])
    chunks = _chunks(path)
    logged = {c.entity_path.lstrip("/") for c in chunks}
    expected = {
        entities.CAMERA,
        entities.IMAGE,
        entities.RGB,
        entities.DEPTH,
        entities.TAGS,
        entities.BASE,
        entities.HANDS,
        entities.OBJECT,
        entities.ACTION_LOG,
        entities.TRANSITION,
        entities.ATG,
        entities.ASPECT,
        entities.Q_VALUES,
        *(f"wrench/{h}/{k}" for h in ("left", "right") for k in ("force", "torque")),
    }
    assert expected <= logged
    for chunk in chunks:
        if not chunk.is_static and not chunk.entity_path.startswith("/wrench"):
            assert set(chunk.timeline_names) == {"sim_time", "step"}, chunk.entity_path
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left
    assert len(rr.chunk.RrdReader(path).store()) > 0  # the footer (chunk manifest) was written
    assert rr.get_global_data_recording() is None  # never the global stream


def test_images_stay_encoded_rgb_as_jpeg_depth_as_the_stored_png(tmp_path: Path) -> None:
    path = tmp_path / "recording-00000.rrd"
    frames = _frames([0, 1])
    _write(path, [0, 1])
    batches = {c.entity_path.lstrip("/"): c.to_record_batch() for c in _chunks(path)}
    rgb, depth = batches[entities.RGB], batches[entities.DEPTH]
    assert not any(n.startswith("Image:") for n in rgb.schema.names)
    assert rgb.column("EncodedImage:media_type").to_pylist()[0] == ["image/jpeg"]
    jpeg = bytes(rgb.column("EncodedImage:blob").to_pylist()[0][0])
    shown = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    stored = cv2.imdecode(np.frombuffer(frames.column("rgb_png")[0].as_py(), np.uint8), 1)
    assert shown.shape == stored.shape
    assert float(np.mean(np.abs(shown.astype(int) - stored))) < 3.0  # a view of the same image
    assert depth.column("EncodedDepthImage:media_type").to_pylist()[0] == ["image/png"]
    png = bytes(depth.column("EncodedDepthImage:blob").to_pylist()[0][0])
    assert png == frames.column("depth_png")[0].as_py()  # the stored bytes, as they are


def test_camera_jpeg_from_the_array_is_the_one_made_from_the_stored_png(tmp_path: Path) -> None:
    """The collector hands write_segment the JPEGs it made from the clean arrays (no PNG decode);
    they are the same bytes the recording makes from the stored PNGs, and they are what it logs."""
    rgb = np.random.default_rng(3).integers(0, 256, (H, W, 3), dtype=np.uint8)
    png = cv2.imencode(".png", rgb[:, :, ::-1])[1].tobytes()  # a frame's PNG (BGR order in cv2)
    assert recording.view_jpeg(rgb) == recording._jpeg(png)
    frames = _frames([0, 1])
    marked = [b"\xff\xd8 step 0", b"\xff\xd8 step 1"]  # recognisable, never decoded here
    path = tmp_path / "recording-00000.rrd"
    write_segment(path, RUN, {"frames": frames}, jpegs=marked)
    batch = next(c.to_record_batch() for c in _chunks(path) if c.entity_path == "/" + entities.RGB)
    logged = [bytes(b[0]) for b in batch.column("EncodedImage:blob").to_pylist()]
    assert logged == marked
    with pytest.raises(ValueError, match="1 camera JPEGs for 2 frames rows"):
        write_segment(tmp_path / "bad.rrd", RUN, {"frames": frames}, jpegs=marked[:1])


def _wrench_rows(path: Path, entity: str) -> list[dict]:
    return [
        row
        for c in _chunks(path)
        if c.entity_path == entity and not c.is_static
        for row in c.to_record_batch().to_pylist()
    ]


def test_wrench_samples_keep_their_own_times(tmp_path: Path) -> None:
    path = tmp_path / "recording-00000.rrd"
    _write(path, [0, 1])
    batches = [
        c.to_record_batch()
        for c in _chunks(path)
        if c.entity_path == "/wrench/left/force" and c.timeline_names == ["sim_time"]
    ]
    # sim_time is a duration, in nanoseconds
    nanos = sorted(t for b in batches for t in b.column("sim_time").cast(pa.int64()).to_pylist())
    expected = [round((1.0 + s + i / 4) * 1e9) for s in (-1, 0, 1) for i in range(4)]
    assert nanos == expected  # every sample of steps -1, 0, 1 on sim_time


def test_wrench_step_timeline_has_one_peak_per_action(tmp_path: Path) -> None:
    path = tmp_path / "recording-00000.rrd"
    _write(path, [0, 1])  # samples i = 0..3 read i newtons on every axis
    per_step = [r for r in _wrench_rows(path, "/wrench/right/torque") if r.get("step") is not None]
    assert sorted(r["step"] for r in per_step) == [0, 1]  # no comb, nothing at step -1
    assert all(r["Scalars:scalars"] == [3.0, 3.0, 3.0] for r in per_step)  # the largest sample


def test_wrench_series_name_their_units(tmp_path: Path) -> None:
    path = tmp_path / "recording-00000.rrd"
    _write(path, [0])
    names = {
        c.entity_path: c.to_record_batch().column("SeriesLines:names").to_pylist()[0]
        for c in _chunks(path)
        if c.is_static and c.entity_path.startswith("/wrench")
    }
    for hand in ("left", "right"):
        assert names[f"/wrench/{hand}/force"] == ["fx (N)", "fy (N)", "fz (N)"]
        assert names[f"/wrench/{hand}/torque"] == ["tx (N·m)", "ty (N·m)", "tz (N·m)"]


def test_graph_is_logged_after_every_step(tmp_path: Path) -> None:
    path = tmp_path / "recording-00000.rrd"
    _write(path, [0, 1, 2])
    for entity in ("/atg", f"/{entities.ASPECT}", f"/{entities.Q_VALUES}"):
        steps = sorted(r["step"] for r in _wrench_rows(path, entity))
        assert steps == [0, 1, 2], entity
    last = max(_wrench_rows(path, "/atg"), key=lambda r: r["step"])
    assert last["GraphNodes:node_ids"] == ["a0", "a1"]
    assert last["GraphEdges:edges"] == [{"first": "a0", "second": "a1"}]
    assert len(last["GraphNodes:positions"]) == 2  # laid out, not left to the force layout


def test_segments_of_one_run_share_the_recording(tmp_path: Path) -> None:
    first, second = tmp_path / "recording-00000.rrd", tmp_path / "recording-00001.rrd"
    _write(first, [0, 1])
    _write(second, [2, 3], with_initial=False)
    ids = {
        (s.application_id, s.recording_id)
        for p in (first, second)
        for s in rr.chunk.RrdReader(p).recordings()
    }
    assert ids == {("atg-lab", RUN)}
    assert rr.chunk.RrdReader(first).blueprints()  # the default layout travels with the data


def _content(path: Path) -> list[tuple[str, bool, list[dict]]]:
    """A recording's chunks without their ids (Rerun makes those from the clock)."""
    rows = []
    for chunk in _chunks(path):
        batch = chunk.to_record_batch()
        kept = [n for n in batch.schema.names if not n.startswith("rerun.controls")]
        rows.append((chunk.entity_path, chunk.is_static, batch.select(kept).to_pylist()))
    return sorted(rows, key=repr)


def test_writer_process_writes_the_same_recording_and_reports_errors(tmp_path: Path) -> None:
    here, there = tmp_path / "here.rrd", tmp_path / "there.rrd"
    _write(here, [0, 1, 2])
    with RecordingWriter() as writer:
        _write(there, [0, 1, 2], write=writer.write)
        assert _content(there) == _content(here)
        # The child's error comes back to the caller, and the writer stays usable.
        with pytest.raises(ValueError, match="run"):
            writer.write(tmp_path / "r.rrd", "other-run", _segment([0], True))
        _write(there, [0, 2], write=writer.write)
        assert _content(there) != _content(here)
    assert not (tmp_path / "r.rrd").exists()


def test_blueprint_can_be_left_out(tmp_path: Path) -> None:
    path = tmp_path / "recording-00000.rrd"
    write_segment(path, RUN, _segment([0], True), blueprint=False)
    assert not rr.chunk.RrdReader(path).blueprints()


def test_rejects_rows_of_another_run(tmp_path: Path) -> None:
    tables = _segment([0], True)
    with pytest.raises(ValueError, match="run"):
        write_segment(tmp_path / "r.rrd", "other-run", tables)
    assert not list(tmp_path.iterdir())


def test_tag_without_a_frame_is_rejected(tmp_path: Path) -> None:
    tags = [TagOutline(step=7, tag_id=0, corners=_corners(0.0))]
    with pytest.raises(ValueError, match="no frame"):
        write_segment(tmp_path / "r.rrd", RUN, _segment([0], True), tags=tags)


def test_records_validate_themselves() -> None:
    with pytest.raises(ValueError, match="4x2"):
        TagOutline(step=0, tag_id=1, corners=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="not in nodes"):
        AtgSnapshot(step=0, nodes=("a",), edges=(AtgEdge("a", "ORBIT", "b", 1, (0.1,), 0.0),))
    with pytest.raises(ValueError, match="current"):
        AtgSnapshot(step=0, nodes=("a",), edges=(), current="b")
    tag = TagOutline(step=0, tag_id=1, corners=_corners(1.0))
    assert tag == TagOutline(step=0, tag_id=1, corners=_corners(1.0).tolist())
    assert hash(tag)  # frozen and hashable: corners are stored as tuples
