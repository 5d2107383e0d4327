"""atglab.images: lossless PNG round trips and clear errors on bad bytes."""

from __future__ import annotations

import numpy as np
import pytest

from atglab.images import (
    decode_depth_png,
    decode_rgb_png,
    depth_to_mm,
    encode_depth_png,
    encode_drawing_png,
    encode_rgb_png,
)
from atglab.seeding import make_rng


@pytest.fixture(scope="module")
def rgb() -> np.ndarray:
    return make_rng(7).integers(0, 256, size=(48, 64, 3), dtype=np.uint8)


@pytest.fixture(scope="module")
def depth_mm() -> np.ndarray:
    return make_rng(8).integers(0, 65536, size=(48, 64), dtype=np.uint16)


def test_rgb_round_trip_is_exact_and_keeps_channel_order(rgb):
    data = encode_rgb_png(rgb)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    back = decode_rgb_png(data, 64, 48)
    assert back.dtype == np.uint8 and back.flags.c_contiguous
    np.testing.assert_array_equal(back, rgb)
    red = np.zeros((4, 4, 3), np.uint8)
    red[..., 0] = 255
    assert decode_rgb_png(encode_rgb_png(red))[0, 0].tolist() == [255, 0, 0]


def test_depth_round_trip_is_exact(depth_mm):
    back = decode_depth_png(encode_depth_png(depth_mm), 64, 48)
    assert back.dtype == np.uint16
    np.testing.assert_array_equal(back, depth_mm)


def test_drawing_round_trip_is_exact_on_a_chart_and_on_noise(rgb):
    chart = np.repeat(np.repeat(rgb[:4, :6], 18, axis=0), 18, axis=1)  # flat blocks, as drawn
    for image in (chart, rgb, np.ascontiguousarray(rgb[::-1, ::2])):
        data = encode_drawing_png(image)
        np.testing.assert_array_equal(decode_rgb_png(data), image)
    assert len(encode_drawing_png(chart)) < len(encode_rgb_png(chart))  # UP suits repeated rows
    with pytest.raises(ValueError, match="rgb must be"):
        encode_drawing_png(rgb[..., 0])


def test_encoding_is_deterministic(rgb, depth_mm):
    assert encode_rgb_png(rgb) == encode_rgb_png(rgb.copy())
    assert encode_depth_png(depth_mm) == encode_depth_png(depth_mm.copy())


def test_depth_to_mm_rounds_clips_and_marks_invalid():
    depth = np.array([[np.nan, np.inf, -1.0, 0.0, 0.0004, 0.0015, 1.2346, 70.0]], np.float32)
    assert depth_to_mm(depth).tolist() == [[0, 0, 0, 0, 1, 2, 1235, 65535]]
    assert depth_to_mm(depth).dtype == np.uint16
    with pytest.raises(ValueError, match="2-D"):
        depth_to_mm(np.zeros(3))


@pytest.mark.parametrize("cut", [0, 8, 40, -30, -1])
def test_truncated_png_is_a_value_error(rgb, cut):
    data = encode_rgb_png(rgb)
    with pytest.raises(ValueError, match="not decodable|empty"):
        decode_rgb_png(data[:cut] if cut else b"")


def test_corrupt_png_is_a_value_error(rgb, depth_mm):
    data = bytearray(encode_rgb_png(rgb))
    data[len(data) // 2] ^= 0xFF
    with pytest.raises(ValueError, match="bad CRC"):
        decode_rgb_png(bytes(data))
    with pytest.raises(ValueError, match="no PNG signature"):
        decode_depth_png(b"not a png at all")


def test_wrong_size_and_wrong_kind_are_value_errors(rgb, depth_mm):
    with pytest.raises(ValueError, match="64x48, expected 640x480"):
        decode_depth_png(encode_depth_png(depth_mm), 640, 480)
    with pytest.raises(ValueError, match="64x48, expected 32x48"):
        decode_rgb_png(encode_rgb_png(rgb), 32, 48)
    with pytest.raises(ValueError, match="16-bit"):
        decode_depth_png(encode_rgb_png(rgb))
    with pytest.raises(ValueError, match="8-bit 3-channel"):
        decode_rgb_png(encode_depth_png(depth_mm))


def test_encoders_reject_wrong_arrays(rgb):
    with pytest.raises(ValueError, match="uint8"):
        encode_rgb_png(rgb.astype(np.float32))
    with pytest.raises(ValueError, match="uint16"):
        encode_depth_png(np.zeros((4, 4), np.float32))
