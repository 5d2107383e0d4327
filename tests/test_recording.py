"""Rerun segments: what write_segment logs, read back with rerun's own RRD reader."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from atglab.schemas import TABLES
from collect import recording
from collect.recording import AtgSnapshot, TagOutline, write_segment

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


def _write(path: Path, actions: list[int], with_initial: bool = True) -> None:
    tags = [TagOutline(step=actions[0], tag_id=3, corners=_corners(5.0))]
    atg = AtgSnapshot(nodes=["a0", "a1"], edges=[("a0", "a1", "ORBIT 0.79")], step=actions[-1])
    write_segment(path, RUN, _segment(actions, with_initial), tags=tags, atg=atg)


def _chunks(path: Path) -> list:
    return list(rr.chunk.RrdReader(path).stream())


def test_segment_holds_every_view_on_both_timelines(tmp_path: Path) -> None:
    path = tmp_path / "recording-00000.rrd"
    _write(path, [0, 1])
    chunks = _chunks(path)
    entities = {c.entity_path.lstrip("/") for c in chunks}
    expected = {
        recording.CAMERA,
        recording.IMAGE,
        recording.RGB,
        recording.DEPTH,
        recording.TAGS,
        recording.BASE,
        recording.HANDS,
        recording.OBJECT,
        recording.ACTION_LOG,
        recording.TRANSITION,
        recording.ATG,
        *(f"wrench/{h}/{k}" for h in ("left", "right") for k in ("force", "torque")),
    }
    assert expected <= entities
    for chunk in chunks:
        if not chunk.is_static:
            assert set(chunk.timeline_names) == {"sim_time", "step"}, chunk.entity_path
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left
    assert len(rr.chunk.RrdReader(path).store()) > 0  # the footer (chunk manifest) was written
    assert rr.get_global_data_recording() is None  # never the global stream


def test_images_stay_encoded_png(tmp_path: Path) -> None:
    path = tmp_path / "recording-00000.rrd"
    _write(path, [0, 1])
    columns = {c.entity_path.lstrip("/"): c.to_record_batch().schema.names for c in _chunks(path)}
    assert any("EncodedImage:blob" in n for n in columns[recording.RGB])
    assert any("EncodedDepthImage:blob" in n for n in columns[recording.DEPTH])
    assert not any(n.startswith("Image:") for n in columns[recording.RGB])


def test_wrench_samples_keep_their_own_times(tmp_path: Path) -> None:
    path = tmp_path / "recording-00000.rrd"
    _write(path, [0, 1])
    batches = [
        c.to_record_batch()
        for c in _chunks(path)
        if c.entity_path == "/wrench/left/force" and not c.is_static
    ]
    steps = [s for b in batches for s in b.column("step").to_pylist()]
    nanos = [t for b in batches for t in b.column("sim_time").cast(pa.int64()).to_pylist()]
    assert sorted(steps) == [-1] * 4 + [0] * 4 + [1] * 4  # steps -1, 0, 1: four samples each
    expected = [round((1.0 + s + i / 4) * 1e9) for s in (-1, 0, 1) for i in range(4)]
    assert sorted(nanos) == expected  # sim_time is a duration, in nanoseconds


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
        AtgSnapshot(nodes=["a"], edges=[("a", "b", "ORBIT")], step=0)
    tag = TagOutline(step=0, tag_id=1, corners=_corners(1.0))
    assert tag == TagOutline(step=0, tag_id=1, corners=_corners(1.0).tolist())
    assert hash(tag)  # frozen and hashable: corners are stored as tuples
