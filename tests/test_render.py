"""The MuJoCo PNG strip (mjx_walk.render) on a built robot, no simulation: frames are qpos rows."""

from types import SimpleNamespace

import numpy as np
import pytest


@pytest.fixture(scope="module")
def model():
    from mjx_walk import config, robot

    cfg = config.load(None, [])
    return robot.build_model(cfg.robot, cfg.sim.physics())


def _frames(m, n):
    qpos = np.repeat(np.asarray(m.qpos0)[None], n, 0)
    # the second half: both shoulders pitched 1.2 rad (the camera tracks the base, so the base
    # moving would not show; the arms do)
    for side in ("left", "right"):
        qpos[n // 2:, m.jnt_qposadr[m.joint(f"{side}_shoulder_pitch").id]] += 1.2
    return SimpleNamespace(qpos=qpos, t=np.arange(n) * 0.01, phase=np.zeros(n, int))


def test_render_frames_tiles_the_chosen_frames(model, tmp_path):
    from PIL import Image

    from mjx_walk import render

    path = tmp_path / "strip.png"
    try:
        idx = render.render_frames(model, _frames(model, 10), str(path), every=3, width=160, height=120,
                                   label=False)
    except Exception as e:  # no OpenGL (EGL/GLFW) on this host
        pytest.skip(f"MuJoCo rendering unavailable: {e}")
    assert idx == [0, 3, 6, 9]  # every 3rd, and the last
    img = np.asarray(Image.open(path)).astype(float)
    assert img.shape == (120, 160 * 4, 3)
    tiles = [img[:, 160 * j:160 * (j + 1)] for j in range(4)]
    assert img.std() > 10  # not blank
    same = np.abs(tiles[0] - tiles[1]).mean()  # the same pose: the same picture (to GL dithering)
    moved = np.abs(tiles[1] - tiles[2]).mean()  # the arms raised: another picture
    assert same < 0.2 and moved > 1.0 and moved > 10 * same, (same, moved)


def test_render_frames_caps_the_tiles(model, tmp_path):
    from mjx_walk import render

    try:
        idx = render.render_frames(model, _frames(model, 100), str(tmp_path / "s.png"), every=1,
                                   width=64, height=48, max_tiles=5, columns=5)
    except Exception as e:
        pytest.skip(f"MuJoCo rendering unavailable: {e}")
    assert len(idx) == 5 and idx == list(range(0, 100, 20))
