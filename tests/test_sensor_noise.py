"""The camera noise model: a pure, seeded function of (seed, frame index, camera) and the image."""

from __future__ import annotations

import numpy as np
import pytest

from atglab.sensor_noise import ImageNoise, apply_image_noise


def _images() -> tuple[np.ndarray, np.ndarray]:
    rgb = np.zeros((48, 64, 3), np.uint8)
    rgb[:, 32:] = 255  # saturated half: the noise must clip, not wrap
    rgb[10:20, 10:20] = 128
    depth = np.full((48, 64), 1000, np.uint16)
    depth[0, :8] = 0  # no reading
    return rgb, depth


NOISE = ImageNoise(seed=4, index=7, pixel_noise=2.0, depth_noise_a=0.001, depth_noise_b=0.0025)


def test_same_key_same_noise_other_key_other_noise() -> None:
    rgb, depth = _images()
    first = apply_image_noise(rgb, depth, NOISE)
    again = apply_image_noise(rgb.copy(), depth.copy(), NOISE)
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    for other in (
        ImageNoise(5, 7, 2.0, 0.001, 0.0025),
        ImageNoise(4, 8, 2.0, 0.001, 0.0025),
        ImageNoise(4, 7, 2.0, 0.001, 0.0025, camera=1),
    ):
        noisy = apply_image_noise(rgb, depth, other)
        assert not np.array_equal(noisy[0], first[0]) and not np.array_equal(noisy[1], first[1])
    assert np.array_equal(rgb, _images()[0])  # the input is never modified


def test_noise_levels_clipping_and_invalid_depth() -> None:
    rgb, depth = _images()
    noisy_rgb, noisy_depth = apply_image_noise(rgb, depth, NOISE)
    grey = noisy_rgb[10:20, 10:20].astype(float) - 128
    assert 1.0 < grey.std() < 3.0
    assert np.array_equal(grey[..., 0], grey[..., 1])  # one luminance draw per pixel
    assert noisy_rgb[:, 32:].min() >= 240 and noisy_rgb.dtype == np.uint8  # clipped at 255
    assert (noisy_depth[0, :8] == 0).all()  # no reading stays no reading
    error = noisy_depth[1:].astype(float) - 1000  # std = 1 mm + 2.5 mm at 1 m
    assert 2.5 < error.std() < 4.5 and abs(error.mean()) < 0.5


def test_zero_levels_give_the_clean_images_back() -> None:
    rgb, depth = _images()
    out = apply_image_noise(rgb, depth, ImageNoise(4, 7, 0.0, 0.0, 0.0))
    assert np.array_equal(out[0], rgb) and np.array_equal(out[1], depth)


def test_bad_keys_and_images_are_refused() -> None:
    with pytest.raises(ValueError, match="index"):
        ImageNoise(4, -1, 2.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="pixel_noise"):
        ImageNoise(4, 0, float("nan"), 0.0, 0.0)
    rgb, depth = _images()
    with pytest.raises(ValueError, match="depth_mm"):
        apply_image_noise(rgb, depth.astype(np.float32), NOISE)
