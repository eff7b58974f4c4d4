"""The ``mu_adapt`` switch (not the paper's): the friction the ``k_yaw_slip`` cap assumes, estimated
from stance-foot spin.

References, none of them the law retyped:
- the heading of a foot (the yaw of eq. (10)'s angles, frames.euler_zmyx_angles) is the yaw of a rotation built as Rz(yaw) Ry(pitch) Rx(roll) by MuJoCo's own
  ``mju_euler2Quat`` / ``mju_quat2Mat`` (any pitch and roll below 90 degrees);
- the estimate after k stances whose loaded foot turned past the threshold is (1 - a)^k, and after
  n ticks without one 1 - (1 - m0)(1 - r dt)^n (closed forms), clipped at its floor;
- on a MuJoCo state with a yawed pelvis, the stance-hip yaw torque with an estimate of 0.5 equals
  the torque with ``k_yaw_slip`` halved instead (the cap is k_yaw_slip x mu x estimate x N x span).
Off, the estimate stays exactly 1, so the cap is the model-mu cap bit for bit. That it is off in
the paper configs: tests/test_shipped.py (every "switch (not the paper's)").
"""

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from mjx_walk.control.controller import control_step, friction_estimate
from mjx_walk.control.frames import euler_zmyx_angles
from mjx_walk.control.params import ControllerConfig, to_params
from mjx_walk.control.state import DSP, SSP_HEEL, SSP_TOE, initial_state

DT = 1e-3


def _mat(yaw, pitch, roll):
    q = np.zeros(4)
    mujoco.mju_euler2Quat(q, np.array([roll, pitch, yaw]), "XYZ")  # MuJoCo: upper case = about fixed axes, x then y then z: Rz Ry Rx
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, q)
    return m.reshape(3, 3)


def test_heading_is_the_yaw_of_a_tilted_foot():
    rng = np.random.default_rng(3)
    for _ in range(20):
        yaw = rng.uniform(-np.pi, np.pi, 2)
        pitch, roll = rng.uniform(-1.2, 1.2, 2), rng.uniform(-1.2, 1.2, 2)
        R = np.stack([_mat(*a) for a in zip(yaw, pitch, roll)])
        # the yaw of Rz Ry Rx is the heading of the body's x axis for any pitch; a roll about x leaves it
        np.testing.assert_allclose(np.asarray(euler_zmyx_angles(jnp.asarray(R))[0]), yaw, atol=1e-5)


@pytest.fixture(scope="module")
def sensors():
    from conftest import legs_apart_state

    return legs_apart_state(5)[3]


def _stance(sensors, cfg, turns, phase=SSP_HEEL, f_stance=300.0, mu0=1.0, step=3, ticks=100, touchdown=True):
    """Stances of ``ticks`` ticks, the stance (left) foot turning from its touchdown heading by the
    angles in ``turns`` (rad, reached linearly); the estimate after them."""
    p = to_params(cfg)
    fn = jax.jit(lambda st, s: friction_estimate(p, st, s, DT))
    st = initial_state(150.0).replace(phase=jnp.int32(phase), stance=jnp.int32(0), step=jnp.int32(step),
                                      mu_share=jnp.float32(mu0))
    yaw0 = 3.1  # near +pi, so a turn wraps through -pi (a small turn, not one of 2 pi)
    for turn in turns:
        for i in range(ticks):
            R = np.stack([_mat(yaw0 + turn * i / (ticks - 1), 0.2, 0.05), np.eye(3)])
            s = sensors.replace(foot_R=jnp.asarray(R, jnp.float32), heel_force=jnp.array([f_stance, 0.0]),
                                toe_force=jnp.array([0.0, 0.0]))
            st = fn(st.replace(new_step=jnp.asarray(touchdown and i == 0)), s)
    return float(st.mu_share)


CFG = dataclasses.replace(ControllerConfig(), mu_adapt=0.2, yaw_slip_turn=0.14, mu_recover=0.0, mu_min_share=0.3)


def test_each_stance_that_turns_past_the_threshold_lowers_the_estimate_once(sensors):
    # three stances turn by 0.3 rad (one of them the other way), one by 0.1: three drops of 20 %
    assert _stance(sensors, CFG, [0.3, -0.3, 0.1, 0.3]) == pytest.approx(0.8 ** 3, rel=1e-5)
    # in toe support too, and never below the floor
    assert _stance(sensors, CFG, [0.3] * 8, phase=SSP_TOE) == pytest.approx(max(0.8 ** 8, 0.3), rel=1e-5)
    # without a new touchdown the stance is the same one: one drop however long it turns
    assert _stance(sensors, CFG, [0.3, 0.6, 0.9], touchdown=False) == pytest.approx(0.8, rel=1e-5)


def test_turns_of_the_first_steps_are_not_counted(sensors):
    # the launch from standing turns the feet on any floor: with mu_skip_steps 8 a stance of step
    # 8 that turns past the threshold leaves the estimate alone, one of step 9 lowers it
    cfg = dataclasses.replace(CFG, mu_skip_steps=8.0)
    assert _stance(sensors, cfg, [0.3, -0.3], step=8) == 1.0
    assert _stance(sensors, cfg, [0.3, -0.3], step=9) == pytest.approx(0.8 ** 2, rel=1e-5)
    assert _stance(sensors, CFG, [0.3, -0.3], step=8) == pytest.approx(0.8 ** 2, rel=1e-5)  # default: counted


def test_no_slip_lets_the_estimate_recover_as_the_closed_form(sensors):
    cfg = dataclasses.replace(CFG, mu_recover=0.5)
    n = 300
    want = 1 - (1 - 0.6) * (1 - 0.5 * DT) ** n
    # a small turn, an unloaded foot, double support, before the first step: no slip
    for kw in (dict(turns=[0.1]), dict(turns=[0.5], f_stance=0.0), dict(turns=[0.5], phase=DSP),
               dict(turns=[0.5], step=0)):
        assert _stance(sensors, cfg, mu0=0.6, ticks=n, **kw) == pytest.approx(want, rel=1e-4), kw


def test_off_the_estimate_stays_exactly_one(sensors):
    assert _stance(sensors, ControllerConfig(), [1.0, -1.0]) == 1.0


def test_the_cap_scales_with_the_estimate_on_a_mujoco_state():
    from conftest import legs_apart_state

    yaw = 0.3  # a yawed pelvis: eq. (19)'s tracking torque asks the stance hip for kp_pelvis x 0.3 N m of yaw
    _, _, idx, s = legs_apart_state(5, pelvis_quat=[np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    s = s.replace(heel_force=jnp.array([60.0, 0.0]), toe_force=jnp.array([40.0, 0.0]))
    step = jax.jit(lambda p, st: control_step(p, st, s, jnp.float32(1.0), jnp.float32(0.8), idx, DT))
    st0 = initial_state(150.0).replace(phase=jnp.int32(SSP_HEEL), stance=jnp.int32(0), step=jnp.int32(3),
                                       t_phase=jnp.float32(0.9), t_step=jnp.float32(0.9),
                                       yaw_td=euler_zmyx_angles(s.foot_R[0])[0])
    yaw_joint = int(idx.hip[0, 0])

    def tau(k_yaw_slip, mu_share):
        cfg = dataclasses.replace(ControllerConfig(), k_yaw_slip=k_yaw_slip, mu_adapt=1.0, mu_recover=0.0)
        out, st = step(to_params(cfg), st0.replace(mu_share=jnp.float32(mu_share)))
        assert int(st.phase) == SSP_HEEL
        return float(out.ctrl[yaw_joint])

    lim = idx.friction * 100.0 * idx.contact_half_span  # N m at k_yaw_slip 1, estimate 1
    full, half_est, half_k = tau(1.0, 1.0), tau(1.0, 0.5), tau(0.5, 1.0)
    assert abs(full) == pytest.approx(lim, rel=1e-4), "the cap must bind on this state"
    assert half_est == pytest.approx(half_k, rel=1e-5) and abs(half_est) == pytest.approx(0.5 * lim, rel=1e-4)
