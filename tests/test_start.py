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


@pytest.mark.parametrize("kind, axis, sign", [("ankle_pitch", 1, +1.0)])
def test_standing_ankle_torque_signs(kind, axis, sign):
    """The sign of the STAND mass-centre law (stance_leg_law, tau_com), from MuJoCo: with every other
    joint held, a positive torque on both ankle pitches moves the mass centre to +Y."""
    from mjx_walk import robot

    cfg = config.load("configs/paper.toml", [])
    m = robot.build_model(cfg.robot)
    act = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)]
    qa = m.jnt_qposadr[m.actuator_trnid[:, 0]]
    da = m.jnt_dofadr[m.actuator_trnid[:, 0]]
    com = {}
    for torque in (8.0, -8.0):
        d = mujoco.MjData(m)
        d.qpos[:] = robot.standing_qpos(cfg.robot)
        q0 = d.qpos.copy()
        for _ in range(150):
            tau = 300.0 * (q0[qa] - d.qpos[qa]) - 10.0 * d.qvel[da]
            tau[[i for i, n in enumerate(act) if kind in n]] = torque
            d.ctrl[:] = tau
            mujoco.mj_step(m, d)
        com[torque] = d.subtree_com[m.body("pelvis").id][axis]
    assert sign * (com[8.0] - com[-8.0]) > 1e-3


def test_the_manual_start_push_is_f_start_then_eq3_from_f_init():
    """push_force: the first push out of STAND (step 0) is f_start; every later push is the state's
    f(i), which eq. (3) grew from f_init (f_start = 0 keeps f_init for the first push too)."""
    from mjx_walk.control.controller import push_force
    from mjx_walk.control.params import ControllerConfig, to_params
    from mjx_walk.control.state import initial_state

    st = initial_state(np.float32(80.0))
    p = to_params(ControllerConfig(f_init=80.0, f_start=220.0))
    assert float(push_force(p, st.replace(step=np.int32(0)))) == 220.0
    assert float(push_force(p, st.replace(step=np.int32(1), f_push=np.float32(95.0)))) == 95.0
    p0 = to_params(ControllerConfig(f_init=80.0))
    assert float(push_force(p0, st.replace(step=np.int32(0)))) == 80.0
