"""Reading pyrender's offscreen framebuffer without the work a pass does not need.

pyrender (pinned 0.1.45) draws every pass into its 4x multisampled framebuffer, resolves colour
and depth into a single-sampled one and reads both, converting depth with boolean-mask indexing
(about 6 ms per 640 x 480 pass on one core). The colour pass needs no depth; the segmentation
pass is drawn with multisampling disabled, so its four samples per pixel are copies of one. A
FramebufferReader replaces the renderer's readback with one that reads what the pass asks for
(colour only, or colour and depth, converted with pyrender's float32 arithmetic), and
`single_sampled()` points the segmentation pass straight at the single-sampled framebuffer (no
4x writes, no resolve). Colour and segmentation are bit-identical to pyrender's public path;
depth agrees to a few steps of the 24-bit depth buffer (micrometres; tests check both). It uses
pyrender's private framebuffer handles; with a pyrender that lacks them the public path is kept.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import TYPE_CHECKING


import numpy as np
from OpenGL import GL

from nocs.type_aliases import Array

if TYPE_CHECKING:
    import pyrender

_ATTRIBUTES = ("_main_fb", "_main_fb_ms", "_main_fb_dims", "_read_main_framebuffer")


def linear_depth_m(window_depth: Array, znear_m: float, zfar_m: float) -> Array:
    """(H, W) float32 window depth in [0, 1] -> metres along the optical axis, 0 where 1 (no
    surface), with pyrender's formula and float32 operation order."""
    ndc = 2.0 * window_depth - 1.0
    with np.errstate(divide="ignore"):
        z = (2.0 * znear_m * zfar_m) / (zfar_m + znear_m - ndc * (zfar_m - znear_m))
    z[window_depth == 1.0] = 0.0
    return z


class FramebufferReader:
    """Replaces `offscreen_renderer._renderer._read_main_framebuffer` (see the module docstring).

    `want_depth` is set by the caller before each pass; the pass then returns (rgba (H, W, 4)
    uint8, depth_m (H, W) float32 or None).
    """

    def __init__(self, offscreen_renderer: pyrender.OffscreenRenderer, znear_m: float, zfar_m: float) -> None:
        self.gl_renderer = offscreen_renderer._renderer
        self.znear_m, self.zfar_m = float(znear_m), float(zfar_m)
        self.want_depth = True
        self.direct = False
        self.active = all(hasattr(self.gl_renderer, a) for a in _ATTRIBUTES)
        if self.active:
            self.gl_renderer._read_main_framebuffer = self._read

    @contextlib.contextmanager
    def single_sampled(self) -> Iterator[None]:
        """Within: passes draw into the single-sampled framebuffer (once it exists) and are read
        from it directly. For passes drawn with multisampling disabled (pyrender's SEG)."""
        r = self.gl_renderer
        if not self.active or r._main_fb is None:
            yield
            return
        multisampled = r._main_fb_ms
        r._main_fb_ms, self.direct = r._main_fb, True
        try:
            yield
        finally:
            r._main_fb_ms, self.direct = multisampled, False

    def _read(self, scene: pyrender.Scene, flags: int) -> tuple[Array, Array | None]:
        r = self.gl_renderer
        width, height = r._main_fb_dims
        if not self.direct:
            GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, r._main_fb_ms)
            GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, r._main_fb)
            GL.glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, GL.GL_COLOR_BUFFER_BIT,
                                 GL.GL_LINEAR)
            if self.want_depth:
                GL.glBlitFramebuffer(0, 0, width, height, 0, 0, width, height,
                                     GL.GL_DEPTH_BUFFER_BIT, GL.GL_NEAREST)
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, r._main_fb)
        depth = None
        if self.want_depth:
            raw = GL.glReadPixels(0, 0, width, height, GL.GL_DEPTH_COMPONENT, GL.GL_FLOAT)
            window = np.frombuffer(raw, dtype=np.float32).reshape(height, width)[::-1]
            depth = linear_depth_m(window, self.znear_m, self.zfar_m)
        raw = GL.glReadPixels(0, 0, width, height, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE)
        rgba = np.frombuffer(raw, dtype=np.uint8).reshape(height, width, 4)[::-1]
        return rgba, depth
