"""Eq. (21)/(22) through MuJoCo: what the joint torques leave on the pelvis, and the map's sign.

The controller's torques for a pushing double support are applied to MuJoCo's own joint axes
(``MjData.xaxis`` after ``mj_forward``, not the controller's sensor read): the moment that the
waist and both hips put on the pelvis is -sum z_j tau_j over the joints whose parent is the pelvis.
The paper's eq. (21) compensates the waist's posture torque (16) only, so during a push the push
part of the waist torque (eq. 9) and the trailing hip's torque stay unbalanced on the pelvis; the
``comp_full_waist`` switch compensates them too, leaving the pelvis with tracking + gravity only.
"""

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from mjx_walk import robot
from mjx_walk.control import posture
from mjx_walk.control.controller import control_step
from mjx_walk.control.params import ControllerConfig, to_params
from mjx_walk.control.state import DSP, initial_state
from mjx_walk.sensors import build_index


@pytest.fixture(scope="module")
def scene():
    from conftest import legs_apart_state

    return legs_apart_state(3, pelvis_quat=[1.0, 0.01, 0.015, 0.0])  # a tilted pelvis: tracking torque != 0


def _torques(scene, full):
    m, d, idx, s = scene
    cfg = dataclasses.replace(ControllerConfig(), comp_full_waist=float(full), push_sweep=1.0,
                              push_min_time=10.0, push_max_time=10.0)
    st = initial_state(150.0).replace(phase=jnp.int32(DSP), pushing=jnp.asarray(True),
                                      tar_push0=jnp.float32(10.0), step=jnp.int32(3))
    out, st2 = jax.jit(lambda p, st, s: control_step(p, st, s, jnp.float32(1.0), jnp.float32(0.8), idx, 1e-3))(
        to_params(cfg), st, s)
    assert int(st2.phase) == DSP and bool(st2.pushing) and float(out.f_des) == pytest.approx(150.0)
    tau = np.asarray(out.ctrl)
    assert np.all(np.abs(tau) < idx.ctrl_limit - 1e-3), "a clipped torque would spoil the balance"
    return tau


def _pelvis_moment(scene, tau):
    """-sum z_j tau_j over the joints between the pelvis and its children, MuJoCo's axes (N m)."""
    m, d, idx, _ = scene
    slots = np.concatenate([idx.waist, idx.hip[0], idx.hip[1]])
    for j in idx.joint_id[slots]:
        assert m.body_parentid[m.jnt_bodyid[j]] == idx.pelvis
    return -sum(d.xaxis[idx.joint_id[k]] * tau[k] for k in slots)


def _tracking_plus_gravity(scene):
    m, d, idx, s = scene
    p = ControllerConfig()
    tr = posture.tracking_torque(s.pelvis_R, jnp.eye(3), s.pelvis_omega, p.kp_pelvis, p.kd_pelvis)
    gr = posture.pelvis_gravity_torque(idx.upper_mass, s.upper_com, idx.pelvis_mass, s.pelvis_com, s.hip_pos[0])
    return np.asarray(tr + gr)


def test_full_compensation_leaves_tracking_and_gravity_only(scene):
    net = _pelvis_moment(scene, _torques(scene, full=True))
    np.testing.assert_allclose(net, _tracking_plus_gravity(scene), atol=0.05)


def test_paper_eq21_leaves_the_push_and_trailing_hip_torques_on_the_pelvis(scene):
    m, d, idx, s = scene
    tau = _torques(scene, full=False)
    residual = _pelvis_moment(scene, tau) - _tracking_plus_gravity(scene)
    # what eq. (21) does not compensate: the waist's push part (eq. 9) and the trailing hip
    p = ControllerConfig()
    waist_push = sum(d.xaxis[idx.joint_id[k]] * tau[k] for k in idx.waist) - np.asarray(
        posture.waist_torque_pcs(s.torso_R, _lean(), s.torso_omega, p.kp_torso, p.kd_torso,
                                 p.k_vf, idx.upper_mass, s.upper_com, s.waist_pos))
    trail = sum(d.xaxis[idx.joint_id[k]] * tau[k] for k in idx.hip[1])
    np.testing.assert_allclose(residual, -(waist_push + trail), atol=0.05)
    # ... and it is not small: of the order of (H_trail - W) x f for f = 150 N
    assert np.linalg.norm(residual) > 3.0


def _lean():
    from mjx_walk.control.frames import euler_zmyx_matrix

    return np.asarray(euler_zmyx_matrix(0.0, 0.0, -ControllerConfig().torso_pitch))


def test_eq22_torque_turns_the_pelvis_its_way_in_mujoco():
    """Stance-hip torques from eq. (22) for a pelvis torque T: MuJoCo's pelvis acceleration points along T."""
    m = robot.build_model(robot.RobotParams(), robot.PhysicsParams(self_collision=False))
    m.opt.gravity[:] = 0
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    idx = build_index(m)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    rng = np.random.default_rng(0)
    for _ in range(5):
        T = rng.normal(size=3) * 10.0
        tau_hip = np.asarray(posture.hip_joint_torques(jnp.asarray(d.xaxis[idx.joint_id[idx.hip[0]]]), jnp.asarray(T)))
        d.ctrl[:] = 0
        d.ctrl[idx.hip[0]] = tau_hip
        mujoco.mj_forward(m, d)
        alpha = d.xmat[idx.pelvis].reshape(3, 3) @ d.qacc[3:6]  # free joint: body-frame angular acc.
        assert alpha @ T > 0.5 * np.linalg.norm(alpha) * np.linalg.norm(T)
