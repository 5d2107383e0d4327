"""A tag's 3-D centre, normal and up axis from the depth image: fit its plane, cast the centre ray.

Why a plane fit: one depth pixel at the centre carries the full depth noise (std a + b z^2, ~4 mm
at 1.1 m) and the millimetre quantisation; solvePnP from four corners turns a fraction of a pixel
of corner error into centimetres of range error at oblique views. A least-squares plane through a
grid of depth samples inside the tag averages both away, and the ray through the projected centre
(the diagonals' crossing) meets that plane at the tag centre. docs/perception.md has the numbers.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from transform._camera import Camera
from transform._tags import TagDetection

_NEXT_CORNER = [1, 2, 3, 0]  # np.roll(corners, -1, axis=0) as an index, at a fraction of its cost
_UNIT_SQUARE = np.array([[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]], np.float32)


@dataclass(frozen=True)
class PlaneSampling:
    grid: int = 15  # samples per side of the grid
    extent: float = 0.7  # fraction of the tag's half-width sampled, clear of its outline
    min_samples: int = 12  # fewer valid depth samples than this: no measurement
    # Samples farther than this many depth-noise stds from the first fit are dropped and the
    # plane refitted (a hand or an edge in front of part of the tag).
    outlier_sigmas: float = 3.0
    outlier_floor: float = 0.002  # m, added to that limit (depth quantisation, edge pixels)

    def __post_init__(self) -> None:
        if self.grid < 3 or not 0.0 < self.extent < 1.0 or self.min_samples < 3:
            raise ValueError(f"invalid plane sampling {self}")

    def square(self) -> np.ndarray:
        """The sample grid on the tag's unit square, shaped for cv2.perspectiveTransform."""
        return _square_grid(self.grid, self.extent)


@functools.cache
def _square_grid(grid: int, extent: float) -> np.ndarray:
    axis = np.linspace(-extent, extent, grid)
    a, b = np.meshgrid(axis, axis)
    square = np.stack([a.ravel(), b.ravel()], -1)[None].astype(np.float32)
    square.setflags(write=False)  # shared by every call
    return square


@dataclass(frozen=True)
class TagMeasurement:
    tag_id: int
    u: float  # pixel centre
    v: float
    position: np.ndarray  # (3,) world, the tag centre
    normal: np.ndarray  # (3,) world unit vector, out of the face (towards the camera's side)
    up: np.ndarray  # (3,) world unit vector in the tag plane, from its bottom edge to its top
    side: float  # m, mean length of the tag's four edges in 3-D
    depth: float  # m, the centre's distance along the optical axis
    samples: int  # depth samples in the final fit
    corners: np.ndarray  # (4, 2) pixels, as detected


def measure_tag(
    detection: TagDetection,
    depth_mm: np.ndarray,
    camera: Camera,
    sampling: PlaneSampling,
    depth_std: Callable[[float], float],
) -> TagMeasurement | None:
    """The tag's pose from `depth_mm` (uint16 mm, 0 = invalid), or None if it cannot be measured.

    `depth_std(z)` is the depth noise model; samples farther from the first plane fit than
    `outlier_sigmas` of it (plus a floor) are dropped and the plane refitted.
    """
    height, width = depth_mm.shape
    homography = cv2.getPerspectiveTransform(_UNIT_SQUARE, detection.corners.astype(np.float32))
    pixels = np.rint(cv2.perspectiveTransform(sampling.square(), homography)[0]).astype(np.int64)
    u, v = pixels[:, 0], pixels[:, 1]
    inside = (u >= 0) & (u < width) & (v >= 0) & (v < height)
    u, v = u[inside], v[inside]
    z = depth_mm[v, u].astype(np.float64) / 1000.0
    valid = z > 0
    if int(valid.sum()) < sampling.min_samples:
        return None
    # Back-project at the pixel whose depth was read, so sample position and depth agree.
    points = camera.rays(u[valid], v[valid]) * z[valid, None]
    fit = _fit_plane(points, sampling, depth_std)
    if fit is None:
        return None
    centroid, normal, count = fit
    ends = np.vstack((detection.corners, detection.centre))  # the four corners and the centre
    rays = camera.rays(ends[:, 0], ends[:, 1])
    on_plane = _on_plane(rays, centroid, normal)
    if on_plane is None:
        return None
    corners_3d, centre_3d = on_plane[:4], on_plane[4]
    up = (corners_3d[0] + corners_3d[1] - corners_3d[3] - corners_3d[2]) / 2.0
    up -= (up @ normal) * normal
    edges = np.linalg.norm(corners_3d - corners_3d[_NEXT_CORNER], axis=1)
    return TagMeasurement(
        tag_id=detection.tag_id,
        u=float(detection.centre[0]),
        v=float(detection.centre[1]),
        position=camera.to_world(centre_3d),
        normal=camera.direction_to_world(normal),
        up=camera.direction_to_world(up / np.linalg.norm(up)),
        side=float(edges.mean()),
        depth=float(centre_3d[2]),
        samples=count,
        corners=detection.corners,
    )


def _fit_plane(
    points: np.ndarray, sampling: PlaneSampling, depth_std: Callable[[float], float]
) -> tuple[np.ndarray, np.ndarray, int] | None:
    """Least-squares plane (centroid, unit normal towards the camera, samples used)."""
    centroid, normal, centred = _plane(points)
    residual = np.abs(centred @ normal)
    limit = sampling.outlier_sigmas * depth_std(float(centroid[2])) + sampling.outlier_floor
    keep = residual <= limit
    if not keep.all():
        if int(keep.sum()) < sampling.min_samples:
            return None
        points = points[keep]
        centroid, normal, _ = _plane(points)
    if normal @ centroid > 0:  # the camera is at the origin: face the normal towards it
        normal = -normal
    return centroid, normal, len(points)


def _plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centroid, the scatter matrix's least eigenvector (the plane normal) and the centred
    points (the residuals' input)."""
    centroid = points.mean(axis=0)
    centred = points - centroid
    _, vectors = np.linalg.eigh(centred.T @ centred)
    return centroid, vectors[:, 0], centred


def _on_plane(rays: np.ndarray, centroid: np.ndarray, normal: np.ndarray) -> np.ndarray | None:
    """Where camera rays (from the origin) meet the plane; None if any ray is parallel to it."""
    denom = rays @ normal
    if np.any(np.abs(denom) < 1e-6):
        return None
    return rays * ((centroid @ normal) / denom)[:, None]
