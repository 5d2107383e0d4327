"""RGB and depth from one render pass of a `mujoco.Renderer`.

`mujoco.Renderer` reads either colour or depth per `render()`, so an RGB-D frame cost two full
passes (on a software GL renderer, ~19 ms + ~9 ms at 640x480). OpenGL leaves both buffers filled
after one pass, and `mjr_readPixels` reads both at once; this does that with the renderer's own
scene and context, and converts the depth exactly as `Renderer.render()` does in depth mode.
tests/test_world.py checks the result against the renderer's two passes.
"""

from __future__ import annotations

import mujoco
import numpy as np

from atglab.images import DEPTH_INVALID_MM, DEPTH_MAX_MM


def render_rgbd(renderer: mujoco.Renderer) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, 3) uint8 RGB and (H, W) float32 depth (m along the optical axis) of the scene.

    Call `renderer.update_scene(...)` first, as for `renderer.render()`.
    """
    rgb, raw, (c_coef, d_coef) = _render(renderer)
    # The same arithmetic as Renderer.render() in depth mode (perspective camera, ZEROFAR map).
    depth = (d_coef / (raw.astype(np.float64) + c_coef)).astype(np.float32)
    return rgb, depth


def render_rgbd_mm(renderer: mujoco.Renderer) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, 3) uint8 RGB and (H, W) uint16 depth in whole millimetres, 0 for no reading.

    The depth the collector stores and perceives, computed in float32 straight from the depth
    buffer (a third of the work of metres in float64 and then atglab.images.depth_to_mm; the two
    differ only where a value sits within float32 rounding of a half millimetre).
    """
    rgb, raw, (c_coef, d_coef) = _render(renderer)
    raw += c_coef
    np.divide(d_coef, raw, out=raw)
    valid = np.isfinite(raw) & (raw > 0)
    raw *= np.float32(1000.0)
    np.rint(raw, out=raw)
    np.clip(raw, 1, DEPTH_MAX_MM, out=raw)
    raw[~valid] = DEPTH_INVALID_MM
    return rgb, raw.astype(np.uint16)


def _render(renderer: mujoco.Renderer) -> tuple[np.ndarray, np.ndarray, tuple]:
    """One pass: RGB and the raw depth buffer (top row first), and the depth map coefficients."""
    # Private members of mujoco.Renderer (mujoco/rendering/classic/renderer.py): the public API
    # has no combined read.
    context, rect, scene = renderer._mjr_context, renderer._rect, renderer._scene
    if context is None:
        raise RuntimeError("render_rgbd called after the renderer was closed")
    if renderer._gl_context:
        renderer._gl_context.make_current()
    rgb = np.empty((renderer.height, renderer.width, 3), dtype=np.uint8)
    raw = np.empty((renderer.height, renderer.width), dtype=np.float32)
    mujoco.mjr_render(rect, scene, context)
    mujoco.mjr_readPixels(rgb, raw, rect, context)
    model = renderer.model
    extent = model.stat.extent
    zfar = np.float32(model.vis.map.zfar * extent)
    znear = np.float32(model.vis.map.znear * extent)
    c_coef = np.float32(-0.5) * (-(zfar + znear) / (zfar - znear)) - np.float32(0.5)
    d_coef = np.float32(-0.5) * (-(np.float32(2) * zfar * znear) / (zfar - znear))
    if renderer._gl_context:  # GL rows run bottom-up
        rgb, raw = np.flipud(rgb), np.ascontiguousarray(np.flipud(raw))
    return rgb, raw, (c_coef, d_coef)
