"""Offscreen rendering that keeps one GL context per process across many small models.

``mujoco.Renderer`` creates a GL context per model (about 0.2 s on this machine's EGL/llvmpipe), which
would dominate a clip that renders in ~20 ms. :class:`ClipRenderer` creates the context once and only a
render context (``MjrContext``, ~10 ms: texture upload) per model. Call :meth:`ClipRenderer.close`
(or use it as a context manager) before the process exits, so EGL tears down cleanly.
"""

from __future__ import annotations

import mujoco
import numpy as np


class ClipRenderer:
    """Renders (H, W, 3) uint8 frames of any model whose offscreen buffer is at most ``max_size``."""

    def __init__(self, max_size: int = 256):
        self.max_size = max_size
        self._gl = mujoco.GLContext(max_size, max_size)
        self._gl.make_current()
        self._model: mujoco.MjModel | None = None
        self._ctx: mujoco.MjrContext | None = None
        self._scene: mujoco.MjvScene | None = None
        self._opt = mujoco.MjvOption()
        self._cam = mujoco.MjvCamera()

    def bind(self, model: mujoco.MjModel) -> None:
        """Upload ``model``'s textures and meshes; call again for each new model."""
        w, h = model.vis.global_.offwidth, model.vis.global_.offheight
        if max(w, h) > self.max_size:
            raise ValueError(f"offscreen buffer {w}x{h} exceeds the renderer's max_size={self.max_size}")
        # Other renderers in this process (e.g. an env's mujoco.Renderer) may have made their own GL
        # context current since; every GL call below must run in ours.
        self._gl.make_current()
        self._free_model()
        self._model = model
        self._ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._ctx)
        self._scene = mujoco.MjvScene(model, maxgeom=max(64, 2 * model.ngeom))

    def render(self, data: mujoco.MjData, camera: str, height: int, width: int) -> np.ndarray:
        """(height, width, 3) uint8 image from the named camera of the bound model."""
        assert self._model is not None, "bind(model) first"
        self._gl.make_current()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = mujoco.mj_name2id(self._model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        mujoco.mjv_updateScene(
            self._model, data, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, self._scene
        )
        viewport = mujoco.MjrRect(0, 0, width, height)
        mujoco.mjr_render(viewport, self._scene, self._ctx)
        rgb = np.empty((height, width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(rgb, None, viewport, self._ctx)
        return rgb[::-1].copy()

    def _free_model(self) -> None:
        if self._ctx is not None:
            self._ctx.free()
        self._ctx = None
        self._scene = None
        self._model = None

    def close(self) -> None:
        self._free_model()
        if self._gl is not None:
            self._gl.free()
            self._gl = None

    def __enter__(self) -> ClipRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
