"""Frames of the traced sideways fall seen from behind (docs/results.md, "The crossing step on
tuned_range_up"): MUJOCO_GL=egl python docs/results/session27_20261224/side_r104_front.py DIR OUT.png,
DIR the run the section names (its trajectory.npz)."""
import sys

import mujoco
import numpy as np
from PIL import Image, ImageDraw

import mjx_walk.robot as R
from mjx_walk import config
from mjx_walk.render import _renderer_context

m = R.build_model(config.load("configs/tuned_range_up_cross.toml").robot)
z = np.load(f"{sys.argv[1]}/trajectory.npz")
t = z["t"][:, 0]
times = [10.40, 10.50, 10.60, 10.70, 10.80, 10.90, 10.98, 11.02, 11.06, 11.10, 11.16, 11.22]
_renderer_context()
r, d = mujoco.Renderer(m, 400, 400), mujoco.MjData(m)
sheet = Image.new("RGB", (6 * 400, 2 * 400))
for j, tt in enumerate(times):
    i = np.searchsorted(t, tt)
    d.qpos[:] = z["qpos"][i, 0]
    mujoco.mj_forward(m, d)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = [d.qpos[0], d.qpos[1], 0.6]
    cam.distance, cam.azimuth, cam.elevation = 2.6, -90, -10
    r.update_scene(d, camera=cam)
    im = Image.fromarray(r.render())
    ImageDraw.Draw(im).text((8, 8), f"t={t[i]:.2f} gap={z['leg_gap'][i, 0]:+.3f}", fill=(255, 255, 255))
    sheet.paste(im, ((j % 6) * 400, (j // 6) * 400))
r.close()
sheet.save(sys.argv[2])
