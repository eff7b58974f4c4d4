"""The standing start's pose (engine.staggered_stance), checked with MuJoCo's own kinematics."""

import dataclasses

import jax
import mujoco
import numpy as np
import pytest

from mjx_walk import config, engine


@pytest.fixture(scope="module")
def posed():
    """pose(toe_pitch, stance) -> (site, body): one engine, one jitted initial state, gains as data."""
    cfg = config.load("configs/paper.toml", ['scenario.start="stand"', "scenario.walkers=1",
                                             "scenario.init_noise=0"])
    eng = engine.Engine(cfg)
    p0 = jax.tree.map(lambda x: x[0], eng.batch_params(cfg))
    init = jax.jit(eng._init_one)
    m = eng.mj_model

    def pose(toe_pitch, stance):
        p = p0.replace(start_stance=np.float32(stance),
                       ctrl=dataclasses.replace(p0.ctrl, stand_toe_pitch=np.float32(toe_pitch)))
        d = mujoco.MjData(m)
        d.qpos[:] = np.asarray(init(p).data.qpos)
        mujoco.mj_kinematics(m, d)
        site = lambda n: d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n)].copy()
        body = lambda n: d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n)].copy()
        return site, body

    return pose


@pytest.mark.parametrize("toe_pitch, stance", [(0.0, 0.25), (0.4, 0.25), (0.6, 0.3), (0.3, 0.22)])
def test_staggered_stance_puts_both_feet_on_the_floor(posed, toe_pitch, stance):
    site, body = posed(toe_pitch, stance)
    lh, lt, rh, rt = (site(n) for n in ("left_heel", "left_toe", "right_heel", "right_toe"))
    # the leading sole flat on the floor, the trailing toe on it, its heel raised by toe_pitch
    assert abs(lh[2]) < 1e-4 and abs(lt[2]) < 1e-4 and abs(rt[2]) < 1e-4
    foot_len = np.linalg.norm(rt[1:] - rh[1:])
    assert np.degrees(np.arcsin(rh[2] / foot_len)) == pytest.approx(np.degrees(toe_pitch), abs=0.05)
    # the ankles stance apart (foot bodies sit at the ankle axis)
    gap = body("left_foot")[1] - body("right_foot")[1]
    assert gap == pytest.approx(stance, abs=1e-4)


def test_staggered_stance_symmetric_without_toe_pitch():
    a, t = engine.staggered_stance(np.float32(0.25), np.float32(0.0), 0.75, 0.05, 0.09)
    assert float(a) == pytest.approx(np.arcsin(0.125 / 0.75), abs=1e-5)
    assert float(t) == pytest.approx(-float(a), abs=1e-5)
