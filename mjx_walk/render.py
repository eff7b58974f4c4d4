"""A strip of frames rendered by MuJoCo into one PNG (``mjx-walk view --png``), to look at a gait.
Needs MuJoCo and Pillow only; without a display it renders through EGL (``MUJOCO_GL=egl``).
"""

from __future__ import annotations

import math
import os

import numpy as np

from mjx_walk.control.state import PHASE_NAMES


def _renderer_context():
    """Make sure MuJoCo's Renderer gets a headless-capable GL context (EGL without a display)."""
    from mujoco.rendering.classic import gl_context

    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    cur = getattr(gl_context, "GLContext", None)
    if cur is not None and "egl" in (getattr(cur, "__module__", "") or ""):
        return None
    if cur is not None and ("osmesa" in cur.__module__):
        return None
    from mujoco.egl import GLContext as EGLContext

    old = cur
    gl_context.GLContext = EGLContext
    return old


def render_frames(mj_model, frames, path: str, every: int = 10, *, walker: int = 0,
                  width: int = 640, height: int = 480, camera: str = "side", columns: int = 6,
                  zoom: float = 1.45, label: bool = True, max_tiles: int = 24) -> list[int]:
    """Render every ``every``-th recorded frame with MuJoCo's renderer and tile them into one PNG.

    ``frames``: an ``engine.Frame`` with leaves ``(n_frames, R, ...)`` (``walker`` picks one) or
    ``(n_frames, ...)``. Uses ``frames.qpos`` (+ ``mj_forward``) and the model camera ``camera``
    with its field of view narrowed by ``zoom`` (on a copy of the model). At most ``max_tiles``
    tiles (the stride grows if needed). Returns the frame indices drawn.
    """
    import copy

    import mujoco
    from PIL import Image, ImageDraw, ImageFont

    qpos = np.asarray(frames.qpos)
    t = np.asarray(frames.t)
    phase = np.asarray(frames.phase)
    if qpos.ndim == 3:
        qpos, t, phase = qpos[:, walker], t[:, walker], phase[:, walker]
    n = qpos.shape[0]
    every = max(1, int(every))
    if n > every * max_tiles:
        every = math.ceil(n / max_tiles)
    idx = list(range(0, n, every))
    if n and idx[-1] != n - 1 and len(idx) < max_tiles:
        idx.append(n - 1)
    cam_id = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_CAMERA, camera) if camera else -1
    if cam_id >= 0 and zoom and zoom != 1.0:
        mj_model = copy.copy(mj_model)
        half = math.radians(float(mj_model.cam_fovy[cam_id])) / 2
        mj_model.cam_fovy[cam_id] = math.degrees(2 * math.atan(math.tan(half) / zoom))
    old = _renderer_context()
    try:
        renderer = mujoco.Renderer(mj_model, height, width)
    finally:
        if old is not None:
            from mujoco.rendering.classic import gl_context

            gl_context.GLContext = old
    data = mujoco.MjData(mj_model)
    cam = cam_id
    try:
        font = ImageFont.load_default(size=max(12, height // 24))
    except TypeError:  # Pillow < 10.1
        font = ImageFont.load_default()
    tiles = []
    try:
        for i in idx:
            data.qpos[:] = qpos[i]
            mujoco.mj_forward(mj_model, data)
            renderer.update_scene(data, camera=cam)
            img = Image.fromarray(renderer.render())
            if label:
                ph = PHASE_NAMES[int(phase[i])] if 0 <= int(phase[i]) < len(PHASE_NAMES) else "?"
                ImageDraw.Draw(img).text((8, 8), f"t = {float(t[i]):.2f} s  {ph}", fill=(255, 255, 255),
                                          font=font)
            tiles.append(img)
    finally:
        renderer.close()
    cols = max(1, min(columns, len(tiles)))
    rows = math.ceil(len(tiles) / cols) if tiles else 1
    sheet = Image.new("RGB", (cols * width, rows * height), (0, 0, 0))
    for j, img in enumerate(tiles):
        sheet.paste(img, ((j % cols) * width, (j // cols) * height))
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    sheet.save(path)
    return idx
