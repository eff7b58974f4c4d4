"""The whole controller: one pure function (params, state, sensors) -> (outputs, state)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from mjx_walk.tree import pytree

from mjx_walk.control import posture, push, swing
from mjx_walk.control.frames import euler_zmyx_matrix, euler_zmyx_angles
from mjx_walk.control.phases import update_phase
from mjx_walk.control.state import DSP, LIP, ControllerState
from mjx_walk.sensors import RobotIndex, Sensors


@pytree
class ControlOutput:
    """Joint torques and the signals that metrics and viewers read (SI units)."""

    ctrl: jax.Array  # (21,) joint torques, N m
    tar: jax.Array  # TAR over the stance (leading) heel, rad
    f_des: jax.Array  # commanded push magnitude now (0 when not pushing), N
    f_push_actual: jax.Array  # trailing foot's ground-reaction magnitude while pushing, N
    push_dir_err: jax.Array  # angle between actual GRF and P->O while pushing on a loaded foot, rad
    push_loaded: jax.Array  # bool: pushing and the trailing foot carries load (error measurable)
    f_lead: jax.Array  # leading (stance) foot normal force, N
    push_dir: jax.Array  # (3,) desired push direction P->O (unit)
    torso_err: jax.Array  # torso orientation error angle, rad
    pelvis_err: jax.Array  # pelvis orientation error angle, rad
    swing_s: jax.Array  # swing phase in [0, 1]


def _pd(kp, kd, q_d, q, qd):
    return kp * (q_d - q) - kd * qd


def control_step(p, st: ControllerState, s: Sensors, t, v_target, idx: RobotIndex, dt, l_thigh, l_calf):
    """One control tick of the paper's controller (pure)."""
    lead = st.stance
    other = 1 - lead
    tar_lead = swing.tar(s.torso_com, s.heel_pos[lead])

    # Swing phase from TAR (for the touchdown test and the swing targets).
    length = swing.step_length(st.v_avg, p.step_length0, p.step_length_gain)
    h_tor = s.torso_com[2] - s.heel_pos[lead][2]
    tar_land = swing.landing_tar(length, h_tor)
    s_swing = swing.swing_progress(tar_lead, st.swing_tar0, tar_land, p.swing_min_sweep)

    st = update_phase(p, st, s, t, v_target, tar_lead, s_swing, idx, dt)
    lead = st.stance
    other = 1 - lead
    in_dsp = (st.phase == DSP) | (st.phase == LIP)
    pushing = (st.phase == DSP) & st.pushing
    tar_lead = swing.tar(s.torso_com, s.heel_pos[lead])
    s_swing = jnp.where(in_dsp, 0.0, swing.swing_progress(tar_lead, st.swing_tar0, tar_land,
                                                                          p.swing_min_sweep))

    q, qd = s.q, s.qd
    ax, an = s.joint_axis, s.joint_anchor
    hip = jnp.asarray(idx.hip)
    waist = jnp.asarray(idx.waist)
    tau = jnp.zeros(21)

    # --- Torso at the waist, eq. (14)-(17).
    r_tor_d = euler_zmyx_matrix(0.0, 0.0, -p.torso_pitch)
    tau_sw_pcs = posture.waist_torque_pcs(s.torso_R, r_tor_d, s.torso_omega, p.kp_torso, p.kd_torso,
                                          p.k_vf, idx.upper_mass, s.upper_com, s.waist_pos)
    tau_waist = posture.waist_joint_torques(ax[waist], tau_sw_pcs)

    # --- Trailing-leg push, eq. (6)-(9) (ankle pitch, hip yaw/roll/pitch, waist yaw/roll/pitch).
    cop = s.cop[other]
    direction = push.push_direction(cop, s.torso_com)
    chain = jnp.concatenate([jnp.asarray(idx.ankle_pitch)[other][None], hip[other], waist])
    signs = jnp.array([1.0, 1.0, 1.0, 1.0, -1.0, -1.0, -1.0])  # the torso is the waist's child
    jac = push.push_jacobian(cop, ax[chain], an[chain], signs)
    # Keep the leading leg loaded (the intent of eq. 5): no push while the leading foot is off.
    f_lead = s.heel_force[lead] + s.toe_force[lead]  # leading-foot normal force, N
    lead_ok = (p.push_lead_force <= 0.0) | (f_lead > p.push_lead_force)
    f_des = jnp.where(pushing & lead_ok, st.f_push, 0.0)
    tau_push = push.push_torques(jac, f_des * direction)
    tau_waist = tau_waist + tau_push[4:] * pushing

    # --- Swing leg (SSP) or lifting trailing leg (DSP after the push).
    v_meas = s.torso_com_vel[1]
    side_sign = jnp.where(other == 0, -1.0, 1.0)
    yaw_pel, roll_pel, pitch_pel = euler_zmyx_angles(s.pelvis_R)  # pelvis, read once per tick
    x_land, y_land = swing.landing_point(s.com, s.torso_com_vel, length, v_meas, v_target,
                                         side_sign, roll_pel, p, s.sole_pos[lead][0])
    ground = s.sole_pos[lead][2]
    target = swing.swing_target(s_swing, st.swing_p0, x_land, y_land, ground,
                                idx.leg_length - l_thigh - l_calf, p.swing_height, p.swing_xy_end)
    lift = s.joint_anchor[jnp.asarray(idx.ankle_pitch)[other]] + jnp.array([0.0, 0.0, p.swing_height])
    target = jnp.where(in_dsp, lift, target)
    d = s.pelvis_R.T @ (target - s.hip_pos[other])
    roll_d, pitch_d, knee_d = swing.leg_ik(d, l_thigh, l_calf)
    # Foot kept level: ankle pitch/roll cancel the chain above them.
    ank_pitch_d = -(pitch_pel + pitch_d - knee_d)
    ank_roll_d = -(roll_pel + roll_d)
    sw_idx = jnp.stack([hip[other, 0], hip[other, 1], hip[other, 2],
                        jnp.asarray(idx.knee)[other], jnp.asarray(idx.ankle_pitch)[other],
                        jnp.asarray(idx.ankle_roll)[other]])
    sw_q_d = jnp.stack([-p.k_yaw_swing * yaw_pel, roll_d, pitch_d, knee_d, ank_pitch_d, ank_roll_d])
    kp_sw = p.kp_swing * jnp.array([1.0, 1.0, 1.0, 1.0, 0.2, 0.2])
    kd_sw = p.kd_swing * jnp.array([1.0, 1.0, 1.0, 1.0, 0.2, 0.2])
    tau_swing = _pd(kp_sw, kd_sw, sw_q_d, q[sw_idx], qd[sw_idx])

    # Trailing leg while pushing: chain torques, knee held, ankle roll passive.
    knee_o = jnp.asarray(idx.knee)[other]
    tau_trail = jnp.stack([tau_push[1], tau_push[2], tau_push[3],
                           _pd(p.kp_knee, p.kd_knee, p.knee_stance, q[knee_o], qd[knee_o]),
                           tau_push[0], 0.0])
    # In LIP and while pushing the trailing leg keeps its chain (zero force in LIP); it lifts after.
    trailing = (st.phase == LIP) | pushing | (p.stand_only > 0.5)
    tau_other = jnp.where(trailing, tau_trail, tau_swing)
    tau = tau.at[sw_idx].set(tau_other)
    other_hip_pcs = ax[hip[other]].T @ tau_other[:3]  # torque the other hip puts on its thigh

    # --- Pelvis at the stance (leading) hip, eq. (19)-(22), compensating waist and other hip.
    tau_tr = posture.tracking_torque(s.pelvis_R, jnp.eye(3), s.pelvis_omega, p.kp_pelvis, p.kd_pelvis)
    tau_gr = posture.pelvis_gravity_torque(idx.upper_mass, s.upper_com, idx.pelvis_mass,
                                           s.pelvis_com, s.hip_pos[lead])
    waist_pcs = ax[waist].T @ tau_waist  # torque the waist joints put on the torso
    tau_pel = posture.hip_torque_pcs(tau_tr, tau_gr, waist_pcs) + other_hip_pcs
    tau_hip = posture.hip_joint_torques(ax[hip[lead]], tau_pel)
    tau = tau.at[hip[lead]].set(tau_hip)
    tau = tau.at[waist].set(tau_waist)

    # --- Stance knee held; stance ankle: pitch near passive, roll regulates the COP.
    knee_l = jnp.asarray(idx.knee)[lead]
    tau = tau.at[knee_l].set(_pd(p.kp_knee, p.kd_knee, p.knee_stance, q[knee_l], qd[knee_l]))
    _, _, pitch_foot = euler_zmyx_angles(s.foot_R[lead])
    ap = jnp.asarray(idx.ankle_pitch)[lead]
    tau = tau.at[ap].set(-p.kp_ankle * pitch_foot - p.kd_ankle * qd[ap])
    # Standing test only: both ankle pitches hold the COM over the middle of the feet (an ankle
    # torque -tau rotates the leg about +x, i.e. moves the COM to -Y).
    stand = p.stand_only > 0.5
    tau_stand = -p.kp_stand * (s.com[1] - 0.5 * (s.sole_pos[0][1] + s.sole_pos[1][1])) \
        - p.kd_stand * s.torso_com_vel[1]
    apb = jnp.asarray(idx.ankle_pitch)
    tau = jnp.where(stand, tau.at[apb].set(tau[apb] + 0.5 * tau_stand), tau)
    # ... and both ankle rolls hold it laterally (an ankle-roll torque -tau pushes the leg to -X).
    tau_stand_x = -p.kp_stand * (s.com[0] - 0.5 * (s.sole_pos[0][0] + s.sole_pos[1][0])) \
        - p.kd_stand * s.torso_com_vel[0]
    arb = jnp.asarray(idx.ankle_roll)
    _, roll_tor, _ = euler_zmyx_angles(s.torso_R)
    roll_rate = -s.torso_omega[1]
    ar = jnp.asarray(idx.ankle_roll)[lead]
    tau_cp = swing.cop_lateral_torque(s.com[0], s.torso_com_vel[0], s.com[2] - ground,
                                      s.sole_pos[lead][0], side_sign, f_lead, 0.04,
                                      p.k_cop_cp, p.cop_cp_offset)
    tau_ar = swing.cop_roll_torque(roll_tor, roll_rate, f_lead, 0.04, p.k_cop_roll, p.kd_cop_roll)
    lim_ar = 0.8 * jnp.maximum(f_lead, 0.0) * 0.04
    tau = tau.at[ar].set(jnp.clip(tau_ar + tau_cp, -lim_ar, lim_ar))
    tau = jnp.where(stand, tau.at[arb].set(0.5 * tau_stand_x), tau)

    # --- Arms swing opposite to the legs.
    sh = jnp.asarray(idx.shoulder)
    hp = q[hip[:, 2]]
    arm_d = jnp.stack([jnp.stack([0.0, 0.1, -p.arm_swing * hp[0]]),
                       jnp.stack([0.0, -0.1, -p.arm_swing * hp[1]])])
    tau = tau.at[sh.reshape(-1)].set(_pd(p.kp_arm, p.kd_arm, arm_d.reshape(-1), q[sh.reshape(-1)],
                                         qd[sh.reshape(-1)]))

    tau = jnp.clip(tau, -idx.ctrl_limit, idx.ctrl_limit)
    grf = s.foot_force[other]
    # The direction error is measured only while the pushing foot is on the ground (a foot in the
    # air has no reaction force and no direction).
    push_loaded = pushing & (s.heel_force[other] + s.toe_force[other] > p.f_liftoff)
    out = ControlOutput(
        ctrl=tau, tar=tar_lead, f_des=f_des,
        f_push_actual=jnp.where(pushing, jnp.linalg.norm(grf), 0.0),
        push_dir_err=jnp.where(push_loaded, push.push_angle_error(grf, direction), 0.0),
        push_loaded=push_loaded,
        f_lead=f_lead, push_dir=direction,
        torso_err=jnp.linalg.norm(posture.angle_axis_error_world(s.torso_R, r_tor_d)),
        pelvis_err=jnp.linalg.norm(posture.angle_axis_error_world(s.pelvis_R, jnp.eye(3))),
        swing_s=s_swing,
    )
    return out, st
