"""The whole controller: one pure function (params, state, sensors) -> (outputs, state).

``control_step`` advances the phase machine, derives the quantities every law shares (a
:class:`Tick`), then adds up the per-limb laws, each ``law(p, s, k, idx, tau) -> (tau, k)``:
torso (waist, eq. 14-17), trailing leg (push, eq. 6-9 and 18), swing leg, pelvis (stance hip,
eq. 19-22), stance leg (knee, two-point-foot ankle, lateral COP) and arms.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from mjx_walk.control import posture, push, swing
from mjx_walk.control.frames import euler_zmyx_angles, euler_zmyx_matrix
from mjx_walk.control.phases import eq5_inputs, update_phase
from mjx_walk.control.state import DSP, LIP, SSP_HEEL, SSP_TOE, STAND, ControllerState
from mjx_walk.sensors import RobotIndex, Sensors
from mjx_walk.tree import pytree


@pytree
class ControlOutput:
    """Joint torques and the signals that metrics and viewers read (SI units)."""

    ctrl: jax.Array  # (nu,) joint torques, N m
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


@pytree
class Tick:
    """What the per-limb laws of one tick share, derived once after the phase update."""

    lead: jax.Array  # int32, stance (leading) leg
    other: jax.Array  # int32, swing or trailing leg
    phase: jax.Array  # int32
    trailing: jax.Array  # bool, the other leg keeps its push chain (LIP, push, standing)
    pushing: jax.Array  # bool
    standing: jax.Array  # bool, STAND phase or the standing test
    tar: jax.Array  # TAR over the leading heel, rad
    length: jax.Array  # step length from the speed law, m
    tar_land: jax.Array  # TAR at which the swing lands, rad
    s_swing: jax.Array  # swing phase in [0, 1] (0 in double support)
    reach: jax.Array  # how far the swing foot reaches below its landing target past s = 1 (swing_reach), m
    f_lead: jax.Array  # leading-foot normal force, N
    f_des: jax.Array  # push magnitude commanded now, N
    direction: jax.Array  # (3,) P -> O unit vector, eq. (6)
    side_sign: jax.Array  # X sign of the swing leg's side
    pelvis_euler: jax.Array  # (3,) yaw, roll, pitch of the pelvis, eq. (10) angles, rad
    r_tor_d: jax.Array  # (3, 3) desired torso orientation
    in_double: jax.Array  # bool, LIP, DSP or standing
    reland: jax.Array  # bool, stall_repush: the swing foot goes back down where it is (SSP)
    catch: jax.Array  # bool, lateral_catch: the swing foot goes down now at the lateral landing point (SSP)
    back_step: jax.Array  # bool, stall_step: this swing follows a backward step (SSP)
    v_target: jax.Array  # target speed now, m/s
    swing_p0: jax.Array  # (3,) swing ankle position at lift-off, m
    tau_sw_pcs: jax.Array  # (3,) eq. (16) torque on the torso (set by the torso law), N m
    t: jax.Array  # time, s
    q_hold: jax.Array  # (nu,) standing pose (ControllerState.q_hold), rad
    rocker_offset: jax.Array  # two-point foot's extra toe-up now (rocker_offset, ramped in over the first steps), rad
    mu_share: jax.Array  # mu_adapt: the friction the yaw cap assumes, share of the model's mu (ControllerState.mu_share)
    widen: jax.Array  # stall_widen: extra lateral landing offset of a step the pendulum will stall on (swing.stall_widening), m


def _pd(kp, kd, q_d, q, qd):
    return kp * (q_d - q) - kd * qd


def leg_line_pitch(hip, ankle):
    """Sagittal angle of the hip -> ankle line from the downward vertical, about +X, rad (> 0: ankle ahead)."""
    d = ankle - hip
    return jnp.arctan2(d[1], -d[2])


def torso_law(p, s: Sensors, k: Tick, idx: RobotIndex, tau):
    """Torso at the waist: PD + virtual force field, eq. (14)-(17)."""
    waist = jnp.asarray(idx.waist)
    tau_sw_pcs = posture.waist_torque_pcs(s.torso_R, k.r_tor_d, s.torso_omega, p.kp_torso, p.kd_torso,
                                          p.k_vf, idx.upper_mass, s.upper_com, s.waist_pos)
    tau = tau.at[waist].add(posture.waist_joint_torques(s.joint_axis[waist], tau_sw_pcs))
    return tau, k.replace(tau_sw_pcs=tau_sw_pcs)


def trailing_leg_law(p, s: Sensors, k: Tick, idx: RobotIndex, tau):
    """Trailing-leg push, eq. (7)-(9) and (18): tau = -J_p^T f on ankle pitch, hip and waist; knee held, ankle roll passive."""
    o = k.other
    hip = jnp.asarray(idx.hip)
    waist = jnp.asarray(idx.waist)
    ap = jnp.asarray(idx.ankle_pitch)[o]
    chain = jnp.concatenate([ap[None], hip[o], waist])
    signs = jnp.array([1.0, 1.0, 1.0, 1.0, -1.0, -1.0, -1.0])  # the torso is the waist's child
    jac = push.push_jacobian(s.cop[o], s.joint_axis[chain], s.joint_anchor[chain], signs)
    tau_push = push.push_torques(jac, k.f_des * k.direction)
    knee = jnp.asarray(idx.knee)[o]
    on = k.trailing
    tau = tau.at[hip[o]].add(jnp.where(on, tau_push[1:4], 0.0))
    tau = tau.at[knee].add(jnp.where(on, _pd(p.kp_knee, p.kd_knee, p.knee_stance, s.q[knee], s.qd[knee]), 0.0))
    tau = tau.at[ap].add(jnp.where(on, tau_push[0], 0.0))
    tau = tau.at[waist].add(jnp.where(k.pushing, tau_push[4:], 0.0))  # eq. (9) part of eq. (18)
    return tau, k


def swing_leg_law(p, s: Sensors, k: Tick, idx: RobotIndex, tau):
    """Swing leg along TAR to its landing point (ours: docs/controller.md); the sole lands perpendicular to the leg (heel first)."""
    lead, o = k.lead, k.other
    hip = jnp.asarray(idx.hip)
    ap = jnp.asarray(idx.ankle_pitch)
    yaw_pel, roll_pel, pitch_pel = k.pelvis_euler[0], k.pelvis_euler[1], k.pelvis_euler[2]
    v_meas = s.torso_com_vel[1]
    x_land, y_land = swing.landing_point(s.com, s.torso_com_vel, k.length, v_meas, k.v_target,
                                         k.side_sign, roll_pel, p, s.sole_pos[lead][0],
                                         s.heel_pos[lead][1] + idx.heel_to_ankle, k.widen, k.back_step)
    ground = s.sole_pos[lead][2]
    target = swing.swing_target(k.s_swing, k.swing_p0, x_land, y_land, ground, idx.ankle_height,
                                p.swing_height, p.swing_xy_end, k.reach)
    foot = idx.heel_to_ankle + idx.toe_to_ankle  # a sole's length, m
    target = swing.passing_clearance(target, s.sole_pos[o], s.sole_pos[lead], k.side_sign,
                                     p.swing_width_min, foot)
    # (foot + 0.05) rounded once as before, then the change: uncross_back 0.05 is bit for bit the old hold
    back = (foot + 0.05) + (p.uncross_back - 0.05)
    target = swing.uncross_behind(target, s.sole_pos[o], s.sole_pos[lead], k.side_sign,
                                  p.swing_width_min, back, p.uncross_behind > 0.5, x_land,
                                  p.uncross_width)
    # stall_repush, lateral_catch: down now (a re-landing with repush_back: a backward step)
    down = swing.put_down_target(x_land, s.joint_anchor[ap[o]][1], s.com[1], ground, idx.ankle_height,
                                 jnp.where(k.reland, p.repush_back, 0.0))
    target = jnp.where(k.reland | k.catch, down, target)
    # After the push (DSP) the trailing leg lifts straight up first.
    lift = s.joint_anchor[ap[o]] + jnp.array([0.0, 0.0, p.swing_height])
    target = jnp.where(k.in_double, lift, target)
    d = s.pelvis_R.T @ (target - s.hip_pos[o])
    roll_d, pitch_d, knee_d = swing.leg_ik(d, idx.thigh_length, idx.calf_length)
    # Sole pitch target: perpendicular to the hip -> ankle line (toe up at heel strike), or level
    # with the flat_foot switch; the ankle cancels the chain above it.
    foot_pitch_d = jnp.where(p.flat_foot > 0.5, 0.0,
                             leg_line_pitch(s.hip_pos[o], target) + p.heel_strike_pitch * k.s_swing)
    ank_pitch_d = foot_pitch_d - (pitch_pel + pitch_d - knee_d)
    ank_roll_d = -(roll_pel + roll_d)
    sw_idx = jnp.stack([hip[o, 0], hip[o, 1], hip[o, 2], jnp.asarray(idx.knee)[o], ap[o],
                        jnp.asarray(idx.ankle_roll)[o]])
    sw_q_d = jnp.stack([-p.k_yaw_swing * yaw_pel, roll_d, pitch_d, knee_d, ank_pitch_d, ank_roll_d])
    kp_sw = p.kp_swing * jnp.array([1.0, 1.0, 1.0, 1.0, 0.2, 0.2])
    kd_sw = p.kd_swing * jnp.array([1.0, 1.0, 1.0, 1.0, 0.2, 0.2])
    tau_sw = _pd(kp_sw, kd_sw, sw_q_d, s.q[sw_idx], s.qd[sw_idx])
    return tau.at[sw_idx].add(jnp.where(k.trailing, 0.0, tau_sw)), k


def pelvis_law(p, s: Sensors, k: Tick, idx: RobotIndex, tau):
    """Pelvis at the stance hip, eq. (19)-(22): tracking + gravity (20) + the waist's eq. (16) torque (21).

    With the ``comp_full_waist`` switch (not the paper's) the hip also compensates the push part of
    the waist torque (eq. 9) and the other hip's torque.
    """
    hip = jnp.asarray(idx.hip)
    waist = jnp.asarray(idx.waist)
    ax = s.joint_axis
    tau_tr = posture.tracking_torque(s.pelvis_R, jnp.eye(3), s.pelvis_omega, p.kp_pelvis, p.kd_pelvis)
    tau_gr = posture.pelvis_gravity_torque(idx.upper_mass, s.upper_com, idx.pelvis_mass,
                                           s.pelvis_com, s.hip_pos[k.lead])
    full = ax[waist].T @ tau[waist] + ax[hip[k.other]].T @ tau[hip[k.other]]
    comp = jnp.where(p.comp_full_waist > 0.5, full, k.tau_sw_pcs)
    tau_pel = posture.hip_torque_pcs(tau_tr, tau_gr, comp)
    tau_hip = posture.hip_joint_torques(ax[hip[k.lead]], tau_pel)
    # Switch (not the paper's): the stance-hip yaw torque kept within what the foot's friction
    # couple can carry (mu N x the contact points' half span), so the stance foot does not spin;
    # mu is the model's, times the estimate of mu_adapt (1 when that switch is off).
    lim = p.k_yaw_slip * (idx.friction * k.mu_share) * jnp.maximum(k.f_lead, 0.0) * idx.contact_half_span
    tau_hip = tau_hip.at[0].set(jnp.where(p.k_yaw_slip > 0.0, jnp.clip(tau_hip[0], -lim, lim), tau_hip[0]))
    # Standing (STAND): both legs carry the pelvis, so both hips share its torque (the other hip
    # would be limp: its push chain carries f = 0; the leading foot then unloaded within 0.25 s).
    tau_hip_o = posture.hip_joint_torques(ax[hip[k.other]], tau_pel)
    tau = tau.at[hip[k.lead]].add(jnp.where(k.standing, 0.5, 1.0) * tau_hip)
    return tau.at[hip[k.other]].add(jnp.where(k.standing, 0.5 * tau_hip_o, 0.0)), k


def stance_leg_law(p, s: Sensors, k: Tick, idx: RobotIndex, tau):
    """Stance leg: knee held; ankle pitch as a two-point foot (heel, then toe) or flat; ankle roll moves the COP."""
    lead = k.lead
    knee = jnp.asarray(idx.knee)[lead]
    tau = tau.at[knee].add(_pd(p.kp_knee, p.kd_knee, p.knee_stance, s.q[knee], s.qd[knee]))
    ap = jnp.asarray(idx.ankle_pitch)
    pitch_feet = euler_zmyx_angles(s.foot_R)[2]  # sole pitch of both feet, rad
    tau_ap = jnp.where(p.flat_foot > 0.5,
                       -p.kp_ankle * pitch_feet[lead] - p.kd_ankle * s.qd[ap[lead]],
                       two_point_foot_torque(p, s, lead, pitch_feet[lead], k.phase == SSP_TOE, idx,
                                             k.rocker_offset))
    # Standing (STAND phase, standing test): both ankle pitches hold the soles flat (the legs and
    # the floor make a rigid triangle), or with flat_foot the COM over the middle of the feet (an
    # ankle torque -tau rotates the leg about +x, i.e. moves the COM to -Y) ...
    tau_stand = -p.kp_stand * (s.com[1] - 0.5 * (s.sole_pos[0][1] + s.sole_pos[1][1])) \
        - p.kd_stand * s.torso_com_vel[1]
    # (the trailing foot, with stand_toe_pitch > 0, on its toe at that heel-up angle)
    stand_pitch = jnp.where(jnp.arange(2) == k.other, -p.stand_toe_pitch, 0.0)
    tau_flat = p.kp_rocker * (stand_pitch - pitch_feet) - p.kd_rocker * s.qd[ap]
    # On its toe the trailing foot no longer makes the triangle rigid: the leading ankle then holds
    # the mass centre stand_com_ahead in front of the leading heel (it would topple over the heel).
    tau_com = -p.kp_stand * (s.com[1] - s.heel_pos[lead][1] - p.stand_com_ahead) - p.kd_stand * s.torso_com_vel[1]
    tau_flat = tau_flat.at[lead].add(jnp.where(p.stand_toe_pitch > 0.0, tau_com, 0.0))
    tau_stand_p = jnp.where(p.flat_foot > 0.5, 0.5 * tau_stand, tau_flat)
    tau = jnp.where(k.standing, tau.at[ap].set(tau_stand_p), tau.at[ap[lead]].add(tau_ap))
    # Through the landing impact the trailing foot (the stance foot until touchdown, now on its
    # toe) keeps its toe-support law, so it is still loaded when the push begins.
    o = k.other
    # (with the lip_push switch the push itself holds it, as in DSP)
    hold = (k.phase == LIP) & (p.lip_trail_hold > 0.5) & (p.flat_foot <= 0.5) & ~k.standing & ~k.pushing
    tau = tau.at[ap[o]].add(jnp.where(hold, two_point_foot_torque(p, s, o, pitch_feet[o], True, idx,
                                                                         k.rocker_offset), 0.0))
    # ... and both ankle rolls hold it laterally (an ankle-roll torque -tau pushes the leg to -X).
    # Open question: the sign of this law against MuJoCo's response (docs/results.md, "Start
    # from standing still"): flipped, it fell sooner, so it stays as it was.
    # (laterally toward the leading foot by stand_com_side of the way from the middle of the feet)
    mid_x = 0.5 * (s.sole_pos[0][0] + s.sole_pos[1][0])
    x_ref = mid_x + p.stand_com_side * (s.sole_pos[lead][0] - mid_x)
    tau_stand_x = -p.kp_stand * (s.com[0] - x_ref) - p.kd_stand * s.torso_com_vel[0]
    ar = jnp.asarray(idx.ankle_roll)
    _, roll_tor, _ = euler_zmyx_angles(s.torso_R)
    roll_rate = -s.torso_omega[1]
    hw = idx.foot_half_width
    tau_cp = swing.cop_lateral_torque(s.com[0], s.torso_com_vel[0], s.com[2] - s.sole_pos[lead][2],
                                      s.sole_pos[lead][0], k.side_sign, k.f_lead, hw,
                                      p.k_cop_cp, p.cop_cp_offset)
    tau_ar = swing.cop_roll_torque(roll_tor, roll_rate, k.f_lead, hw, p.k_cop_roll, p.kd_cop_roll)
    lim_ar = 0.8 * jnp.maximum(k.f_lead, 0.0) * hw
    tau = jnp.where(k.standing, tau.at[ar].set(0.5 * tau_stand_x),
                    tau.at[ar[lead]].add(jnp.clip(tau_ar + tau_cp, -lim_ar, lim_ar)))
    return tau, k


def two_point_foot_torque(p, s: Sensors, side, pitch_foot, on_toe, idx: RobotIndex, offset=0.0):
    """Stance ankle pitch of the two-point foot (III-A), N m.

    The sole is held perpendicular to the hip -> ankle line, so the foot rolls with the leg: toe
    up on the heel while the ankle is ahead of the hip, heel up on the toe after. A feed-forward
    ``k_pivot_ff`` x the moment of the foot's ground reaction about the ankle, taken at the
    sub-phase's contact point (heel in SSP_HEEL/LIP/DSP, toe in SSP_TOE), keeps the load on that
    one point.
    """
    ap = jnp.asarray(idx.ankle_pitch)[side]
    anchor = s.joint_anchor[ap]
    target = leg_line_pitch(s.hip_pos[side], anchor) + offset
    pivot = jnp.where(on_toe, s.toe_pos[side], s.heel_pos[side])
    moment = jnp.dot(s.joint_axis[ap], jnp.cross(pivot - anchor, s.foot_force[side]))
    return p.kp_rocker * (target - pitch_foot) - p.kd_rocker * s.qd[ap] - p.k_pivot_ff * moment


def arm_law(p, s: Sensors, k: Tick, idx: RobotIndex, tau):
    """Arms swing opposite to the legs: shoulder pitch follows -arm_swing x the same-side hip pitch."""
    sh = jnp.asarray(idx.shoulder).reshape(-1)
    hp = s.q[jnp.asarray(idx.hip)[:, 2]]
    arm_d = jnp.stack([jnp.stack([0.0, 0.1, -p.arm_swing * hp[0]]),
                       jnp.stack([0.0, -0.1, -p.arm_swing * hp[1]])]).reshape(-1)
    return tau.at[sh].add(_pd(p.kp_arm, p.kd_arm, arm_d, s.q[sh], s.qd[sh])), k


def stand_hold_law(p, s: Sensors, k: Tick, idx: RobotIndex, tau):
    """Standing by joint hold (ours, ``stand_hold_kp`` > 0): in STAND the leg joints hold the
    initial pose, its pelvis shifted over ``stand_shift_time`` before the start toward the leading foot.

    The shift (dx, dy), m, moves the pelvis over fixed soles: each leg's hip -> ankle vector of the
    held pose (``swing.leg_fk``) less the shift, back through ``swing.leg_ik``, and the ankles turned
    so each sole keeps its pitch and roll; a smoothstep in time that ends at ``start_time``. Off (0)
    the leg torques of the other laws are unchanged (bitwise).
    """
    hip = jnp.asarray(idx.hip)
    ap = jnp.asarray(idx.ankle_pitch)
    ar = jnp.asarray(idx.ankle_roll)
    kn = jnp.asarray(idx.knee)
    u = jnp.clip((k.t - (p.start_time - p.stand_shift_time)) / jnp.maximum(p.stand_shift_time, 1e-3), 0.0, 1.0)
    w = u * u * (3.0 - 2.0 * u)
    # toward the leading foot: the swing (trailing) side is side_sign, the leading foot the other way
    shift = jnp.stack([-k.side_sign * p.stand_shift_side, p.stand_shift_ahead, 0.0]) * w
    q = k.q_hold
    tau_new = tau
    for side in range(2):
        roll0, pitch0, knee0 = q[hip[side, 1]], q[hip[side, 2]], q[kn[side]]
        d0 = swing.leg_fk(roll0, pitch0, knee0, idx.thigh_length, idx.calf_length)
        roll1, pitch1, knee1 = swing.leg_ik(d0 - shift, idx.thigh_length, idx.calf_length)
        j = jnp.stack([hip[side, 0], hip[side, 1], hip[side, 2], kn[side], ap[side], ar[side]])
        q_d = jnp.stack([q[hip[side, 0]], roll1, pitch1, knee1,
                         q[ap[side]] + (pitch0 - knee0) - (pitch1 - knee1), q[ar[side]] + roll0 - roll1])
        tau_new = tau_new.at[j].set(_pd(p.stand_hold_kp, p.stand_hold_kd, q_d, s.q[j], s.qd[j]))
    on = k.standing & (p.stand_hold_kp > 0.0)
    return jnp.where(on, tau_new, tau), k


LIMB_LAWS = (torso_law, trailing_leg_law, swing_leg_law, pelvis_law, stance_leg_law, arm_law, stand_hold_law)


def push_force(p, st: ControllerState):
    """Magnitude of this step's push, N: f(i) of eq. (3), or ``f_start`` for the first push out of STAND (the manual start)."""
    return jnp.where((st.step == 0) & (p.f_start > 0.0), p.f_start, st.f_push)


def stalled_push_force(p, st: ControllerState, s: Sensors, lead, idx: RobotIndex):
    """This tick's push magnitude, N: ``push_force``, or with ``push_stall_floor`` raised toward the
    eq. (5) cap (leg angle and speed now) while the pendulum will not carry the mass centre over
    the leading heel (``swing.apex_speed`` under ``push_stall_speed``; ours), after the manual start."""
    f = push_force(p, st)
    cap = push.push_force_cap(*eq5_inputs(s), idx.total_mass, idx.leg_length)
    v_apex = swing.apex_speed(s.torso_com_vel[1], s.torso_com[1] - s.heel_pos[lead][1],
                              s.torso_com[2] - s.heel_pos[lead][2])
    share = jnp.where(st.step > 0, p.push_stall_floor, 0.0)  # not the manual start's push (step 0)
    return push.stall_push_floor(f, cap, v_apex, share, p.push_stall_speed)


def swing_phase(p, st: ControllerState, tar_lead, tar_land, t):
    """The swing phase s in [0, 1]: TAR's (``swing_progress``), or a hurried swing's (``hurried_progress``)."""
    s_tar = swing.swing_progress(tar_lead, st.swing_tar0, tar_land, p.swing_min_sweep)
    return swing.hurried_progress(s_tar, t - st.t_phase, st.hurry, p.swing_hurry_time)


def friction_estimate(p, st: ControllerState, s: Sensors, dt):
    """Switch mu_adapt (ours, not the paper's): the friction the yaw cap assumes, from stance-foot spin.

    The stance foot's heading is taken at its touchdown. Once a stance, when that foot, loaded
    (above f_liftoff) in single support after the first touchdown (after ``mu_skip_steps`` steps:
    the launch from standing turns the feet on any floor), has turned by more than
    ``yaw_slip_turn`` (rad) from it, it has slipped: the estimate falls by ``mu_adapt`` of itself.
    Otherwise it returns toward 1 (the model's mu) at ``mu_recover`` of the gap per second. Kept
    within [mu_min_share, 1]; exactly 1 while the switch is off.
    """
    heading = euler_zmyx_angles(s.foot_R[st.stance])[0]  # yaw of eq. (10): the foot's x axis about world z
    ref = jnp.where(st.new_step, heading, st.yaw_td)
    turn = jnp.abs(jnp.mod(heading - ref + jnp.pi, 2.0 * jnp.pi) - jnp.pi)  # wrapped to [0, pi]
    ssp = (st.phase == SSP_HEEL) | (st.phase == SSP_TOE)
    loaded = s.heel_force[st.stance] + s.toe_force[st.stance] > p.f_liftoff
    seen = st.slip_seen & ~st.new_step
    slip = ssp & loaded & (st.step > jnp.maximum(p.mu_skip_steps, 0.0)) & (turn > p.yaw_slip_turn) & ~seen
    mu = jnp.where(slip, st.mu_share * (1.0 - p.mu_adapt), st.mu_share + p.mu_recover * dt * (1.0 - st.mu_share))
    mu = jnp.clip(mu, p.mu_min_share, 1.0)
    return st.replace(yaw_td=ref, slip_seen=seen | slip, mu_share=jnp.where(p.mu_adapt > 0.0, mu, st.mu_share))


def desired_lean(p, st: ControllerState, v_target):
    """Forward lean of the torso's reference, eq. (11), rad: upright in the paper; ours, the
    ``lean_per_speed`` schedule on the target speed plus, with ``lean_per_push``, the lean for this
    step's push magnitude f(i) (off: the schedule alone, bit for bit)."""
    lean = posture.torso_lean(v_target, p.torso_pitch, p.lean_per_speed, p.lean_speed0)
    return jnp.where(p.lean_per_push > 0.0,
                     lean + posture.push_lean(st.f_push, p.lean_per_push, p.lean_push0, p.lean_push_max), lean)


def control_step(p, st: ControllerState, s: Sensors, t, v_target, idx: RobotIndex, dt):
    """One control tick of the paper's controller (pure)."""
    # Swing phase from TAR for the touchdown test, before the phase update.
    lead = st.stance
    h_lead = s.torso_com[2] - s.heel_pos[lead][2]
    v_apex = swing.apex_speed(s.torso_com_vel[1], s.torso_com[1] - s.heel_pos[lead][1], h_lead)
    length = swing.step_length(swing.step_speed(st.v_avg, v_apex, p.step_speed_apex),
                               p.step_length0, p.step_length_gain, p.step_length_max)
    tar_land = swing.landing_tar(length, h_lead)
    tar_lead = swing.tar(s.torso_com, s.heel_pos[lead])
    st = update_phase(p, st, s, t, v_target, tar_lead, swing_phase(p, st, tar_lead, tar_land, t), idx, dt)
    st = friction_estimate(p, st, s, dt)

    lead = st.stance
    other = 1 - lead
    standing = (st.phase == STAND) | (p.stand_only > 0.5)
    in_double = (st.phase == DSP) | (st.phase == LIP) | standing
    # lip_push (not the paper's): the push also runs through the landing impact (LIP)
    pushing = ((st.phase == DSP) & st.pushing) | ((st.phase == LIP) & (p.lip_push > 0.5) & ~standing)
    tar_lead = swing.tar(s.torso_com, s.heel_pos[lead])
    f_lead = s.heel_force[lead] + s.toe_force[lead]
    lead_ok = (p.push_lead_force <= 0.0) | (f_lead > p.push_lead_force)  # push gate (not the paper's)
    direction = push.forward_tilt_direction(push.lateral_cut_direction(
        push.push_direction(s.cop[other], s.torso_com), p.push_lateral_cut), p.push_tilt)
    k = Tick(
        lead=lead, other=other, phase=st.phase,
        trailing=(st.phase == LIP) | pushing | standing, pushing=pushing, standing=standing,
        tar=tar_lead, length=length, tar_land=tar_land,
        s_swing=jnp.where(in_double, 0.0, swing_phase(p, st, tar_lead, tar_land, t)),
        reach=jnp.where(in_double, 0.0, swing.reach_depth(tar_lead, st.swing_tar0, tar_land, p.swing_min_sweep,
                                                          p.swing_reach, p.reach_dead)),
        f_lead=f_lead, f_des=jnp.where(pushing & lead_ok, stalled_push_force(p, st, s, lead, idx), 0.0), direction=direction,
        side_sign=jnp.where(other == 0, -1.0, 1.0),
        pelvis_euler=jnp.stack(euler_zmyx_angles(s.pelvis_R)),
        r_tor_d=euler_zmyx_matrix(0.0, 0.0, -desired_lean(p, st, v_target)), in_double=in_double,
        reland=st.reland & ~in_double, catch=st.catch & ~in_double, back_step=st.back_step & ~in_double,
        v_target=v_target, swing_p0=st.swing_p0, tau_sw_pcs=jnp.zeros(3), t=t, q_hold=st.q_hold,
        rocker_offset=p.rocker_offset * jnp.clip(st.step / jnp.maximum(p.rocker_ramp_steps, 1e-6), 0.0, 1.0),
        mu_share=st.mu_share,
        # stall_widen (ours): not on the manual start's steps (step 0), as push_stall_floor
        widen=jnp.where(st.step > 0, swing.stall_widening(
            s.torso_com_vel[1], s.torso_com[1] - s.heel_pos[lead][1], s.torso_com[2] - s.heel_pos[lead][2],
            p.stall_widen, p.widen_speed), 0.0),
    )
    tau = jnp.zeros(idx.nu)
    for law in LIMB_LAWS:
        tau, k = law(p, s, k, idx, tau)
    tau = jnp.clip(tau, -idx.ctrl_limit, idx.ctrl_limit)

    grf = s.foot_force[other]
    # The direction error is measured only while the pushing foot is on the ground (a foot in the
    # air has no reaction force and no direction).
    push_loaded = pushing & (s.heel_force[other] + s.toe_force[other] > p.f_liftoff)
    out = ControlOutput(
        ctrl=tau, tar=tar_lead, f_des=k.f_des,
        f_push_actual=jnp.where(pushing, jnp.linalg.norm(grf), 0.0),
        push_dir_err=jnp.where(push_loaded, push.push_angle_error(grf, direction), 0.0),
        push_loaded=push_loaded, f_lead=f_lead, push_dir=direction,
        torso_err=jnp.linalg.norm(posture.angle_axis_error_world(s.torso_R, k.r_tor_d)),
        pelvis_err=jnp.linalg.norm(posture.angle_axis_error_world(s.pelvis_R, jnp.eye(3))),
        swing_s=k.s_swing,
    )
    return out, st
