"""The camera's sensor noise: a pure function of (seed, frame index, camera) and the clean image.

The collector stores the noise-free render (losslessly) and the key of its noise; perception, online
and offline, sees `apply_image_noise(clean, key)`. Both sides call this one function on the same
stored arrays, so they see the same noisy image bit for bit, and the frames table stays small
(noise is incompressible: a noisy frame is ~8x the bytes of its clean render).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from atglab.images import DEPTH_INVALID_MM, DEPTH_MAX_MM
from atglab.seeding import Stream, make_rng

HEAD_CAMERA = 0  # the camera index in the noise key (the head camera is the only one perceived)


@dataclass(frozen=True)
class ImageNoise:
    """Which noise a frame got: its key and the noise levels (all zero: no noise)."""

    seed: int  # the run's seed
    index: int  # the world's count of perceived frames since reset (step + 1 in a run)
    pixel_noise: float  # std of the per-pixel luminance grain, in 8-bit levels
    depth_noise_a: float  # m, depth std = a + b * z^2
    depth_noise_b: float  # 1/m
    camera: int = HEAD_CAMERA

    def __post_init__(self) -> None:
        for name in ("seed", "index", "camera"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
                raise ValueError(f"image noise {name} must be an int >= 0, got {value!r}")
            object.__setattr__(self, name, int(value))
        for name in ("pixel_noise", "depth_noise_a", "depth_noise_b"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"image noise {name} must be finite and >= 0, got {value!r}")
            object.__setattr__(self, name, value)


def draw_image_noise(noise: ImageNoise, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """The frame's two standard-normal fields (RGB grain, depth ripple), float32 of `shape`.

    They depend on the key alone, not on the image, so the world draws the next frame's on a
    worker thread while the action simulates (numpy fills arrays without the GIL).
    """
    rng = make_rng(noise.seed, Stream.IMAGE_NOISE, noise.index, noise.camera)
    # Both draws always happen, in this order, so the depth noise never depends on the RGB level.
    grain = rng.standard_normal(shape, dtype=np.float32)
    ripple = rng.standard_normal(shape, dtype=np.float32)
    return grain, ripple


def apply_image_noise(
    rgb: np.ndarray,
    depth_mm: np.ndarray,
    noise: ImageNoise,
    draws: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The noisy (RGB uint8, depth uint16 mm) a camera reports for the clean render.

    `noisy_rgb` then `noisy_depth` (below) on the frame's draws: `draws` are
    `draw_image_noise(noise, shape)` when already made (they are consumed), else drawn here.
    """
    rgb, depth_mm = np.asarray(rgb), np.asarray(depth_mm)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    if depth_mm.dtype != np.uint16 or depth_mm.shape != rgb.shape[:2]:
        raise ValueError(f"depth_mm must be uint16 {rgb.shape[:2]}, got {depth_mm.shape}")
    grain, ripple = draws if draws is not None else draw_image_noise(noise, depth_mm.shape)
    if grain.shape != depth_mm.shape or ripple.shape != depth_mm.shape:
        raise ValueError(f"noise draws are {grain.shape}, the image {depth_mm.shape}")
    return noisy_rgb(rgb, noise, grain), noisy_depth(depth_mm, noise, ripple)


def noisy_rgb(rgb: np.ndarray, noise: ImageNoise, grain: np.ndarray) -> np.ndarray:
    """RGB: one luminance draw per pixel (not per channel), rounded, added, clipped to 0..255.

    `grain` is the frame's first draw (consumed). Split from the depth so that a caller can
    start on the image while the depth is still being made (collect/world.py).
    """
    if noise.pixel_noise <= 0:
        return rgb.copy()
    # Rounded once per pixel and added as an integer: the same as rounding each channel's
    # sum (the clean value is whole), at a fraction of the float work.
    grain *= np.float32(noise.pixel_noise)
    step = np.rint(grain, out=grain).astype(np.int16)
    noisy = rgb.astype(np.int16)
    noisy += step[:, :, None]
    return np.clip(noisy, 0, 255, out=noisy).astype(np.uint8)


def noisy_depth(depth_mm: np.ndarray, noise: ImageNoise, ripple: np.ndarray) -> np.ndarray:
    """Depth: a draw per pixel scaled by a + b z^2, added to the clean millimetre depth and
    rounded to whole millimetres (at least 1); pixels without a reading stay without one.

    `ripple` is the frame's second draw (consumed).
    """
    if noise.depth_noise_a <= 0 and noise.depth_noise_b <= 0:
        return depth_mm.copy()
    # In millimetres: std(z) = a + b z^2 with z = d / 1000 is 1000 a + (b / 1000) d^2.
    d = depth_mm.astype(np.float32)
    std = d * d
    std *= np.float32(noise.depth_noise_b / 1000.0)
    std += np.float32(noise.depth_noise_a * 1000.0)
    std *= ripple
    d += std
    np.rint(d, out=d)
    np.clip(d, 1, DEPTH_MAX_MM, out=d)
    d[depth_mm == DEPTH_INVALID_MM] = DEPTH_INVALID_MM  # no reading stays no reading
    return d.astype(np.uint16)
