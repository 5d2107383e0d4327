"""PNG codecs for the `frames` table: 8-bit RGB and 16-bit depth in millimetres.

The collector stores the noise-free render through these encoders (PNG is lossless, so decoding
gives back the exact arrays) and perception sees atglab.sensor_noise applied to those arrays, online
and offline alike (atglab.frames). Depth is quantised to whole millimetres *before* the noise and
anything perceiving it, for the same reason.
"""

from __future__ import annotations

import struct
import zlib

import cv2
import numpy as np
from zlib_ng import zlib_ng

DEPTH_INVALID_MM = 0  # a depth pixel with no reading (non-finite, zero or negative depth)
DEPTH_MAX_MM = 65535  # farther readings saturate here
# Tuned on clean 640x480 renders (docs/data.md, "Frame storage"). One fixed filter per kind: RGB
# compresses best with SUB (a render is flat along rows), depth with UP (a surface changes slowly
# from row to row). Deflate is zlib-ng's, which at these levels writes files a little smaller
# than zlib's level 6 (OpenCV's encoder) in less than half the CPU (5.4 ms against 12.3 ms a
# frame): the encoding shares the second core with the renderer while the next action simulates.
_RGB_LEVEL = 5
_DEPTH_LEVEL = 7
_DRAWING_LEVEL = 2  # charts drawn for the recording: 0.7 ms and 22 KiB for a 651 x 453 one
_FILTER_SUB, _FILTER_UP = 1, 2  # PNG filter types, one byte in front of each row
_COLOUR_GREY, _COLOUR_RGB = 0, 2  # PNG colour types


def depth_to_mm(depth_m: np.ndarray) -> np.ndarray:
    """Metres (float) -> uint16 millimetres, rounded to nearest; invalid readings become 0."""
    depth = np.asarray(depth_m)
    if depth.ndim != 2:
        raise ValueError(f"depth must be a 2-D array, got shape {depth.shape}")
    # In place on one float64 buffer (the product is exact float64 arithmetic, as before): this
    # runs on every observation, online perception included, and is ~4x faster than temporaries.
    mm = np.multiply(depth, 1000.0, dtype=np.float64)
    np.rint(mm, out=mm)
    # A positive depth below 0.5 mm would round to the invalid code; keep it as 1 mm instead.
    np.clip(mm, 1, DEPTH_MAX_MM, out=mm)
    mm[~np.isfinite(depth) | ~(depth > 0.0)] = DEPTH_INVALID_MM
    return mm.astype(np.uint16)


def encode_rgb_png(rgb: np.ndarray) -> bytes:
    """An (H, W, 3) uint8 RGB image as PNG bytes (stored as RGB, so any viewer shows it right)."""
    array = _checked_rgb(rgb)
    rows = array.reshape(array.shape[0], -1)
    return _png(array.shape[1], array.shape[0], 8, _COLOUR_RGB, _sub(rows, 3), _RGB_LEVEL)


def encode_drawing_png(rgb: np.ndarray) -> bytes:
    """A drawn (H, W, 3) uint8 RGB image, such as a labelled chart, as PNG bytes: flat colours in
    blocks of repeated rows compress best with UP, and fast at level 2 (docs/data.md)."""
    array = _checked_rgb(rgb)
    rows = array.reshape(array.shape[0], -1)
    return _png(array.shape[1], array.shape[0], 8, _COLOUR_RGB, _up(rows), _DRAWING_LEVEL)


def encode_depth_png(depth_mm: np.ndarray) -> bytes:
    """An (H, W) uint16 millimetre depth image as a 16-bit greyscale PNG."""
    array = np.asarray(depth_mm)
    if array.dtype != np.uint16 or array.ndim != 2:
        raise ValueError(f"depth_mm must be (H, W) uint16, got {array.shape} {array.dtype}")
    rows = array.astype(">u2").view(np.uint8).reshape(array.shape[0], -1)  # PNG is big-endian
    return _png(array.shape[1], array.shape[0], 16, _COLOUR_GREY, _up(rows), _DEPTH_LEVEL)


def _checked_rgb(rgb: np.ndarray) -> np.ndarray:
    array = np.asarray(rgb)
    if array.dtype != np.uint8 or array.ndim != 3 or array.shape[2] != 3:
        raise ValueError(f"rgb must be (H, W, 3) uint8, got {array.shape} {array.dtype}")
    return array


def _sub(rows: np.ndarray, bpp: int) -> np.ndarray:
    """SUB-filtered rows: each byte minus the same byte of the pixel `bpp` bytes to its left."""
    filtered = np.empty((rows.shape[0], rows.shape[1] + 1), np.uint8)
    filtered[:, 0] = _FILTER_SUB
    filtered[:, 1 : bpp + 1] = rows[:, :bpp]
    np.subtract(rows[:, bpp:], rows[:, :-bpp], out=filtered[:, bpp + 1 :])
    return filtered


def _up(rows: np.ndarray) -> np.ndarray:
    """UP-filtered rows: each byte minus the same byte of the row above."""
    filtered = np.empty((rows.shape[0], rows.shape[1] + 1), np.uint8)
    filtered[:, 0] = _FILTER_UP
    filtered[0, 1:] = rows[0]
    np.subtract(rows[1:], rows[:-1], out=filtered[1:, 1:])
    return filtered


def _png(width: int, height: int, bits: int, colour: int, rows: np.ndarray, level: int) -> bytes:
    """A PNG file of already filtered rows: signature, IHDR, one IDAT, IEND (PNG spec, 5.2-5.6)."""
    header = struct.pack(">IIBBBBB", width, height, bits, colour, 0, 0, 0)
    data = zlib_ng.compress(rows.data.cast("B"), level)  # the rows, not a copy made under the GIL
    return b"".join(
        [_PNG_SIGNATURE, _chunk(b"IHDR", header), _chunk(b"IDAT", data), _chunk(b"IEND", b"")]
    )


def _chunk(kind: bytes, data: bytes) -> bytes:
    crc = zlib.crc32(data, zlib.crc32(kind))
    return b"".join([struct.pack(">I", len(data)), kind, data, struct.pack(">I", crc)])


def decode_rgb_png(data: bytes, width: int | None = None, height: int | None = None) -> np.ndarray:
    """PNG bytes -> (H, W, 3) uint8 RGB; ValueError if undecodable, not RGB or not W x H."""
    image = _decode(data, "rgb")
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"rgb PNG is not 8-bit 3-channel (got {image.shape} {image.dtype})")
    _check_size(image, width, height, "rgb")
    return np.ascontiguousarray(image[:, :, ::-1])


def decode_depth_png(
    data: bytes, width: int | None = None, height: int | None = None
) -> np.ndarray:
    """16-bit PNG bytes -> (H, W) uint16 mm; ValueError if undecodable, not 16-bit or not W x H."""
    image = _decode(data, "depth")
    if image.dtype != np.uint16 or image.ndim != 2:
        raise ValueError(
            f"depth PNG is not 16-bit single-channel (got {image.shape} {image.dtype})"
        )
    _check_size(image, width, height, "depth")
    return image


def _decode(data: bytes, what: str) -> np.ndarray:
    if not isinstance(data, bytes | bytearray | memoryview) or len(data) == 0:
        raise ValueError(f"{what} PNG is empty or not bytes")
    data = bytes(data)
    _check_png_chunks(data, what)
    try:
        image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error as exc:  # OpenCV raises on some malformed buffers and returns None on others
        raise ValueError(f"{what} PNG is not decodable ({exc.msg})") from exc
    if image is None:
        raise ValueError(f"{what} PNG is not decodable")
    return image


def _check_size(image: np.ndarray, width: int | None, height: int | None, what: str) -> None:
    h, w = image.shape[:2]
    if (width is not None and w != width) or (height is not None and h != height):
        raise ValueError(f"{what} PNG is {w}x{h}, expected {width}x{height}")


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _check_png_chunks(data: bytes, what: str) -> None:
    """Walk the chunk list and verify every CRC before libpng sees the bytes.

    A damaged PNG then fails with a precise message here instead of libpng printing its own
    complaint to stderr.
    """
    if not data.startswith(_PNG_SIGNATURE):
        raise ValueError(f"{what} PNG is not decodable (no PNG signature)")
    pos = len(_PNG_SIGNATURE)
    while True:
        if pos + 8 > len(data):
            raise ValueError(f"{what} PNG is not decodable (truncated before IEND)")
        length, raw_kind = struct.unpack(">I4s", data[pos : pos + 8])
        kind = raw_kind.decode("latin-1")
        end = pos + 8 + length + 4
        if end > len(data):
            raise ValueError(f"{what} PNG is not decodable (truncated {kind} chunk)")
        body = data[pos + 4 : pos + 8 + length]
        (crc,) = struct.unpack(">I", data[end - 4 : end])
        if zlib.crc32(body) != crc:
            raise ValueError(f"{what} PNG is not decodable (bad CRC in {kind} chunk)")
        if kind == "IEND":
            return
        pos = end
