"""A `frames` row back to images: the clean render it stores, or the noisy image perception saw.

A frames row holds the noise-free head-camera render (lossless PNGs) and the key of its sensor
noise (atglab.sensor_noise). `perceived_images(row)` is the image and depth the robot perceived,
bit for bit; the offline transform reads frames through it, so online and offline perception agree.
A row is any mapping from column name to value: `pyarrow.Table.to_pylist()`, or a DuckDB result.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from atglab.images import decode_depth_png, decode_rgb_png
from atglab.sensor_noise import ImageNoise, apply_image_noise

NOISE_COLUMNS = ("noise_seed", "noise_index", "pixel_noise", "depth_noise_a", "depth_noise_b")


def frame_noise(row: Mapping[str, Any]) -> ImageNoise:
    """The sensor-noise key and levels a frames row records."""
    missing = [c for c in NOISE_COLUMNS if row.get(c) is None]
    if missing:
        raise ValueError(f"frames row has no {missing[0]}")
    return ImageNoise(
        seed=row["noise_seed"],
        index=row["noise_index"],
        pixel_noise=row["pixel_noise"],
        depth_noise_a=row["depth_noise_a"],
        depth_noise_b=row["depth_noise_b"],
    )


def clean_images(row: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """The stored noise-free render: (H, W, 3) uint8 RGB and (H, W) uint16 depth in mm."""
    width, height = row.get("width"), row.get("height")
    rgb = decode_rgb_png(row["rgb_png"], width, height)
    depth_mm = decode_depth_png(row["depth_png"], width, height)
    return rgb, depth_mm


def perceived_images(row: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """What the robot perceived at this frame: noisy RGB (uint8) and depth (uint16 mm)."""
    noise = frame_noise(row)
    rgb, depth_mm = clean_images(row)
    return apply_image_noise(rgb, depth_mm, noise)
