"""transform's pure parts on synthetic inputs: camera maths, plane measurement, filter, order."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from atglab.seeding import make_rng
from collect.config import NoiseConfig
from transform import (
    EMPTY_VISUAL,
    DetectorConfig,
    HandReading,
    Perception,
    PerceptionConfig,
    SensorFrame,
)
from transform._aspect import aspect_string, canonical_order, sweep_keys
from transform._camera import Camera, quat_to_matrix
from transform._filter import PositionFilter
from transform._measure import PlaneSampling, measure_tag
from transform._object import ObjectFrame, frame_rotation, fuse_centre
from transform._tags import TagDetection, _diagonal_crossing

FX, CX, CY, W, H = 579.4, 319.5, 239.5, 640, 480


def _look_at_quat(pitch: float) -> np.ndarray:
    """A camera (MuJoCo convention) at yaw 0 looking along world +x, pitched down by `pitch`."""
    # Camera axes in the world: x = right = -y_world; -z = forward; y = up.
    forward = np.array([math.cos(pitch), 0.0, -math.sin(pitch)])
    right = np.array([0.0, -1.0, 0.0])
    up = np.cross(right, forward)
    rot = np.column_stack([right, up, -forward])
    w = math.sqrt(max(0.0, 1.0 + np.trace(rot))) / 2.0
    return np.array(
        [
            w,
            (rot[2, 1] - rot[1, 2]) / (4 * w),
            (rot[0, 2] - rot[2, 0]) / (4 * w),
            (rot[1, 0] - rot[0, 1]) / (4 * w),
        ]
    )


def _camera(pitch: float = 0.5, position=(0.0, 0.0, 0.85)) -> Camera:
    return Camera.from_pose(FX, FX, CX, CY, np.array(position), _look_at_quat(pitch))


def _project(camera: Camera, world: np.ndarray) -> np.ndarray:
    cv = (np.asarray(world) - camera.position) @ camera.cv_to_world
    return np.stack(
        [
            camera.cx + camera.fx * cv[..., 0] / cv[..., 2],
            camera.cy + camera.fy * cv[..., 1] / cv[..., 2],
        ],
        -1,
    )


def _plane_depth(camera: Camera, point: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """The depth image (metres along the optical axis) of an infinite plane."""
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    rays = camera.rays(u.ravel(), v.ravel())
    n_cv = camera.cv_to_world.T @ normal
    p_cv = camera.cv_to_world.T @ (point - camera.position)
    z = (p_cv @ n_cv) / (rays @ n_cv)
    return z.reshape(H, W)


def test_camera_matches_the_documented_projection():
    """collect/observation.py: u = cx + fx x / -z, v = cy - fy y / -z in the MuJoCo frame."""
    quat = _look_at_quat(0.4)
    cam = Camera.from_pose(FX, FX, CX, CY, np.zeros(3), quat)
    world = np.array([1.0, 0.2, -0.3])
    gl = quat_to_matrix(quat).T @ world
    expected = [CX + FX * gl[0] / -gl[2], CY - FX * gl[1] / -gl[2]]
    np.testing.assert_allclose(_project(cam, world), expected)
    depth = -gl[2]
    back = cam.to_world(cam.rays(np.array([expected[0]]), np.array([expected[1]])) * depth)
    np.testing.assert_allclose(back[0], world, atol=1e-12)
    np.testing.assert_allclose(cam.level_right(), [0.0, -1.0, 0.0], atol=1e-12)


def test_diagonal_crossing_is_the_projected_centre():
    cam = _camera()
    centre = np.array([1.0, 0.1, 0.2])
    corners = (
        centre
        + np.array([[-1, 1, 1], [1, 1, 1], [1, -1, -1], [-1, -1, -1]])
        * 0.1
        * np.array([0.0, 1.0, 1.0])
        + np.array([[0.05, 0, 0], [-0.05, 0, 0], [-0.05, 0, 0], [0.05, 0, 0]])
    )
    px = _project(cam, corners)
    np.testing.assert_allclose(_diagonal_crossing(px), _project(cam, centre), atol=1e-9)


@pytest.mark.parametrize("yaw_deg", [0.0, 35.0, 70.0])
def test_plane_measurement_recovers_pose_from_quantised_depth(yaw_deg):
    cam = _camera(pitch=0.6)
    yaw = math.radians(yaw_deg)
    normal = np.array([-math.cos(yaw), -math.sin(yaw), 0.0])  # faces back towards the camera
    centre = np.array([1.0, 0.05, 0.145])
    right = np.cross(normal, [0.0, 0.0, 1.0])  # viewer's right on that face
    up = np.array([0.0, 0.0, 1.0])
    half = 0.1
    corners = centre + half * np.array([-right + up, right + up, right - up, -right - up])
    px = _project(cam, corners)
    detection = TagDetection(3, px, _diagonal_crossing(px))
    depth_mm = np.rint(_plane_depth(cam, centre, normal) * 1000).astype(np.uint16)
    tag = measure_tag(detection, depth_mm, cam, PlaneSampling(), PerceptionConfig().depth_std)
    assert tag is not None
    np.testing.assert_allclose(tag.position, centre, atol=1.5e-3)
    assert tag.normal @ normal > math.cos(math.radians(1.0))
    assert tag.up @ up > math.cos(math.radians(1.0))
    assert tag.side == pytest.approx(0.2, abs=0.005)


def test_plane_measurement_ignores_an_occluder_and_needs_depth():
    cam = _camera(pitch=0.6)
    normal = np.array([-1.0, 0.0, 0.0])
    centre = np.array([1.0, 0.0, 0.145])
    corners = centre + 0.1 * np.array([[0, 1, 1], [0, -1, 1], [0, -1, -1], [0, 1, -1]])
    px = _project(cam, corners)
    detection = TagDetection(0, px, _diagonal_crossing(px))
    depth = _plane_depth(cam, centre, normal)
    u0, v0 = int(px[:, 0].min()), int(px[:, 1].min())
    depth[v0 : v0 + 25, u0 : u0 + 25] -= 0.1  # a hand 10 cm in front of one corner
    depth_mm = np.rint(depth * 1000).astype(np.uint16)
    tag = measure_tag(detection, depth_mm, cam, PlaneSampling(), PerceptionConfig().depth_std)
    assert tag is not None and np.linalg.norm(tag.position - centre) < 1.5e-3
    no_depth = np.zeros_like(depth_mm)
    assert (
        measure_tag(detection, no_depth, cam, PlaneSampling(), PerceptionConfig().depth_std) is None
    )


def test_filter_is_the_inverse_variance_mean():
    """Reference oracle: a static KF with Q = 0 equals the closed-form weighted average."""
    rng = make_rng(3)
    truth = np.array([1.0, -0.5, 0.2])
    stds = rng.uniform(0.002, 0.01, 20)
    kf = None
    norms = []
    for i, std in enumerate(stds):
        z = truth + rng.normal(0.0, std, 3)
        if kf is None:
            kf = PositionFilter(z, std**2 * np.eye(3))
            zs, ws = [z], [1 / std**2]
        else:
            kf.update(z, std**2 * np.eye(3))
            zs.append(z)
            ws.append(1 / std**2)
        norms.append(np.linalg.norm(kf.covariance, 2))
        expected = np.average(np.array(zs), axis=0, weights=ws)
        np.testing.assert_allclose(kf.mean, expected, atol=1e-12)
        np.testing.assert_allclose(kf.covariance, np.eye(3) / sum(ws), rtol=1e-9)
        assert kf.count == i + 1
    assert all(b < a for a, b in zip(norms, norms[1:], strict=False))


def test_object_frame_axes():
    side = frame_rotation(np.array([0.6, 0.8, 0.01]), np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(side @ side.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(side[:, 0], [0.6, 0.8, 0.0], atol=0.01)
    np.testing.assert_allclose(side[:, 2], [0.0, 0.0, 1.0])
    top = frame_rotation(np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]))
    np.testing.assert_allclose(top[:, 0], [0.0, 1.0, 0.0], atol=1e-12)
    origin = np.array([1.0, 2.0, 0.145])
    frame = ObjectFrame(origin, side)
    np.testing.assert_allclose(frame.point(origin + 0.1 * side[:, 0]), [0.1, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(
        frame.covariance(side @ np.diag([1.0, 2.0, 3.0]) @ side.T),
        np.diag([1.0, 2.0, 3.0]),
        atol=1e-12,
    )
    votes = [(np.array([1.0, 0.0, 0.0]), np.eye(3)), (np.array([2.0, 0.0, 0.0]), 3 * np.eye(3))]
    np.testing.assert_allclose(fuse_centre(votes), [1.25, 0.0, 0.0])


def test_aspect_strings():
    assert aspect_string([], []) == EMPTY_VISUAL == "-"
    assert aspect_string(["ARtag:0", "ARtag:4"], []) == "ARtag:0 ARtag:4"
    assert aspect_string(["ARtag:0"], ["grasp"]) == "ARtag:0 | grasp"
    assert aspect_string([], ["grasp"]) == "- | grasp"


def _cube_tags(phi: float, pitch_noise: float = 0.0) -> tuple[np.ndarray, list[int]]:
    """Tag centres of a cube at the origin seen from bearing phi: visible side tags + top."""
    positions, ids = [np.array([0.0, 0.0, 0.29])], [4]
    for k in range(4):
        n = np.array([math.cos(k * math.pi / 2), math.sin(k * math.pi / 2), 0.0])
        if n @ [math.cos(phi), math.sin(phi), 0.0] > 0.15:
            positions.append(n * 0.145 + [0.0, 0.0, 0.145])
            ids.append(k)
    return np.array(positions), ids


@settings(max_examples=200, deadline=None)
@given(phi=st.floats(-math.pi, math.pi), seed=st.integers(0, 2**31 - 1))
def test_canonical_order_is_permutation_invariant_and_noise_robust(phi, seed):
    positions, ids = _cube_tags(phi)
    right = np.array([-math.sin(phi), math.cos(phi), 0.0])  # camera at bearing phi, facing in
    slope = PerceptionConfig().sweep_slope
    reference = [ids[i] for i in canonical_order(sweep_keys(positions, right, slope), ids)]
    assert reference[-1] == 4  # the top tag is above every side tag: last in the sweep
    rng = make_rng(seed)
    perm = rng.permutation(len(ids))
    noisy = positions[perm] + rng.normal(0.0, 0.005, positions.shape)  # 5 mm, > our error
    tilted = right + rng.normal(0.0, 0.05, 3)  # and a few degrees of heading error
    order = canonical_order(
        sweep_keys(noisy, tilted / np.linalg.norm(tilted), slope), [ids[i] for i in perm]
    )
    assert [ids[perm[i]] for i in order] == reference


def test_configs_validate_themselves():
    nominal = NoiseConfig()
    cfg = PerceptionConfig()
    assert (cfg.depth_noise_a, cfg.depth_noise_b) == (nominal.depth_noise_a, nominal.depth_noise_b)
    with pytest.raises(ValueError, match="cube_size"):
        PerceptionConfig(cube_size=0.0)
    with pytest.raises(ValueError, match="depth_noise_b"):
        PerceptionConfig(depth_noise_b=float("nan"))
    with pytest.raises(ValueError, match="adaptive_window"):
        DetectorConfig(adaptive_window=4)
    with pytest.raises(ValueError, match="threshold_constant"):
        DetectorConfig(threshold_constant=0.0)


def _frame(step: int, **changes) -> SensorFrame:
    fields = dict(
        step=step,
        sim_time=0.1,
        rgb=np.full((H, W, 3), 128, np.uint8),
        depth_mm=np.full((H, W), 1000, np.uint16),
        fx=FX,
        fy=FX,
        cx=CX,
        cy=CY,
        cam_pos=np.zeros(3),
        cam_quat=np.array([1.0, 0.0, 0.0, 0.0]),
        left=HandReading(np.zeros(3), np.array([0.0, 0.2, 0.5])),
        right=HandReading(np.zeros(3), np.array([0.0, -0.2, 0.5])),
    )
    fields.update(changes)
    return SensorFrame(**fields)


def test_sensor_frame_validates_its_inputs():
    with pytest.raises(ValueError, match="depth_mm must be uint16"):
        _frame(0, depth_mm=np.full((H, W), 1.0, np.float32))
    with pytest.raises(ValueError, match="depth_mm must be uint16 of shape"):
        _frame(0, depth_mm=np.zeros((240, 320), np.uint16))
    with pytest.raises(ValueError, match="rgb"):
        _frame(0, rgb=np.zeros((H, W), np.uint8))
    with pytest.raises(ValueError, match="cam_pos"):
        _frame(0, cam_pos=np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="hand force"):
        HandReading(np.array([np.nan, 0.0, 0.0]), np.zeros(3))
    with pytest.raises(ValueError, match="step must be an int"):
        _frame(1.5)


def test_blank_view_is_the_empty_aspect_and_steps_must_increase():
    perception = Perception()
    percept = perception.observe(_frame(-1))
    assert percept.aspect == EMPTY_VISUAL and percept.feature_ids == () and percept.centre is None
    with pytest.raises(ValueError, match="increasing step order"):
        perception.observe(_frame(-1))
