"""Orientation control of torso (waist, eq. 14-18) and pelvis (stance hip, eq. 19-22)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from mjx_walk.control.frames import G, angle_axis_error_world, axes_inverse_map

# g in the PCS, m/s^2 (a NumPy constant: a jnp array here would start a JAX backend at import time,
# which put the GPU's start into the warm start's import_s, docs/benchmarks.md)
GRAVITY = np.array([0.0, 0.0, -G], np.float32)


def tracking_torque(r_actual, r_desired, omega, kp, kd):
    """PD tracking torque (kp psi + kd psi_dot) a in PCS axes, eq. (14)/(19); psi_dot from the gyro (N m)."""
    eps = angle_axis_error_world(r_actual, r_desired)
    return kp * eps - kd * omega


def torso_lean(v_target, pitch0, per_speed, speed0):
    """Desired forward lean of the torso, rad (ours, ``lean_per_speed``; the paper's reference of
    eq. (11) is upright): ``pitch0`` plus ``per_speed`` (rad s/m) per m/s of target speed (m/s)
    above ``speed0`` (m/s). With ``per_speed`` 0 it is ``pitch0``, bit for bit."""
    return pitch0 + per_speed * jnp.maximum(v_target - speed0, 0.0)


def push_lean(f_push, per_push, f0, lean_max):
    """Forward lean added for the step's push magnitude, rad (ours, ``lean_per_push``): ``per_push``
    (rad/N) per N of f(i) (eq. 3, N) above ``f0`` (N), within [0, ``lean_max``] (rad); 0 for
    ``per_push`` 0 (``controller.desired_lean`` leaves it out then, bit for bit)."""
    return jnp.clip(per_push * (f_push - f0), 0.0, lean_max)


def virtual_field_torque(k_vf, m_tor, torso_com, waist_pos):
    """Virtual force field torque k_vf m_tor (OW x g), eq. (15) (N m)."""
    return k_vf * m_tor * jnp.cross(waist_pos - torso_com, GRAVITY)


def waist_torque_pcs(r_tor, r_tor_d, omega_tor, kp, kd, k_vf, m_tor, torso_com, waist_pos):
    """Torso driving torque in the PCS, eq. (16): tracking + field (N m), applied to the torso."""
    return (tracking_torque(r_tor, r_tor_d, omega_tor, kp, kd)
            + virtual_field_torque(k_vf, m_tor, torso_com, waist_pos))


def waist_joint_torques(waist_axes, tau_pcs):
    """Waist joint torques from the PCS torque on the torso, eq. (17) (N m)."""
    return axes_inverse_map(waist_axes, tau_pcs)


def pelvis_gravity_torque(m_tor, torso_com, m_pel, pelvis_com, hip_pos):
    """Gravity compensation of torso and pelvis about the stance hip, eq. (20) (N m)."""
    return (m_tor * jnp.cross(hip_pos - torso_com, GRAVITY)
            + m_pel * jnp.cross(hip_pos - pelvis_com, GRAVITY))


def hip_torque_pcs(tau_tr, tau_gr, tau_waist):
    """Total torque on the pelvis at the stance hip, eq. (21) (N m)."""
    return tau_tr + tau_gr + tau_waist


def hip_joint_torques(hip_axes, tau_pelvis_pcs):
    """Stance-hip joint torques, eq. (22) (N m).

    The pelvis is the hip joint's parent, so the joint torques that put ``tau`` on the pelvis
    satisfy sum_i z_i tau_i = -tau.
    """
    return -axes_inverse_map(hip_axes, tau_pelvis_pcs)
