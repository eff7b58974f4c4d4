"""Hybrid phase machine of the paper (III-B, IV-A, Fig. 2), switched by sensor events only.

SSP (heel, then toe) -> touchdown of the swing foot -> LIP (until the leading foot's force
passes its peak) -> DSP (trailing leg pushes, then lifts) -> lift-off -> SSP on the other leg.
"""

from __future__ import annotations

import jax.numpy as jnp

from mjx_walk.control import push as push_law
from mjx_walk.control.state import DSP, LIP, SSP_HEEL, SSP_TOE, ControllerState


def leg_angle(hip, ankle_a, ankle_b):
    """Angle between the two legs (hip -> ankle lines), rad (phi of eq. 1-5)."""
    a = ankle_a - hip
    b = ankle_b - hip
    c = jnp.dot(a, b) / jnp.maximum(jnp.linalg.norm(a) * jnp.linalg.norm(b), 1e-6)
    return jnp.arccos(jnp.clip(c, -1.0, 1.0))


def update_phase(p, st: ControllerState, s, t, v_target, tar_lead, swing_s, idx, dt) -> ControllerState:
    """Advance the phase machine one control tick (pure; every branch is a ``jnp.where``)."""
    lead = st.stance
    other = 1 - lead
    f_lead = s.heel_force[lead] + s.toe_force[lead]
    f_other = s.heel_force[other] + s.toe_force[other]
    in_ssp = (st.phase == SSP_HEEL) | (st.phase == SSP_TOE)
    t_in = t - st.t_phase
    vd_sum = st.vd_sum + v_target * dt

    # --- SSP: heel/toe sub-phase from the stance foot's sensors; touchdown of the swing foot.
    sub = jnp.where(s.heel_force[lead] > p.f_liftoff, SSP_HEEL,
                    jnp.where(s.toe_force[lead] > p.f_liftoff, SSP_TOE, st.phase))
    touchdown = in_ssp & (t_in > p.min_swing_time) & (f_other > p.f_contact) & (swing_s > 0.5)

    # Step bookkeeping at touchdown: average speed, eq. (3) update with the eq. (5) cap.
    dt_step = jnp.maximum(t - st.t_step, 1e-3)
    v_a = (s.torso_com[1] - st.y_step) / dt_step
    v_d = vd_sum / dt_step
    e_new = v_d - v_a
    f_next = push_law.push_force_update(st.f_push, e_new, st.e1, p.k1, p.k2)
    hip_mid = 0.5 * (s.hip_pos[0] + s.hip_pos[1])
    ankle = s.sole_pos
    phi = leg_angle(hip_mid, ankle[0], ankle[1])
    v_now = jnp.linalg.norm(s.torso_com_vel[1:])
    cap = push_law.push_force_cap(phi, v_now, idx.total_mass, idx.leg_length)
    capped = f_next > cap
    f_next = jnp.clip(jnp.minimum(f_next, cap), p.f_min, None)
    length = jnp.abs(s.heel_pos[other][1] - s.heel_pos[lead][1])

    # --- LIP: from touchdown until the leading foot's force passes its peak.
    in_lip = st.phase == LIP
    peak = jnp.maximum(st.lip_peak, f_lead)
    lip_done = in_lip & (((f_lead < 0.9 * peak) & (t_in > 0.005)) | (t_in > p.lip_max_time))

    # --- DSP: push until TAR over the leading heel passes push_end_tar or time runs out; then the
    # trailing leg lifts, and its lift-off starts the next SSP.
    in_dsp = st.phase == DSP
    push_stop = in_dsp & st.pushing & ((tar_lead > p.push_end_tar) | (t_in > p.push_max_time))
    liftoff = in_dsp & ~st.pushing & ((f_other < p.f_liftoff) | (t_in > p.push_max_time + 0.4))

    phase = jnp.where(in_ssp, sub, st.phase)
    phase = jnp.where(touchdown, LIP, phase)
    phase = jnp.where(lip_done, DSP, phase)
    phase = jnp.where(liftoff, SSP_HEEL, phase)
    stance = jnp.where(touchdown, other, lead)
    changed = touchdown | lip_done | liftoff
    # Pushing flag: on when DSP starts, off at push_stop.
    pushing = jnp.where(lip_done, True, jnp.where(push_stop, False, st.pushing))
    # Standing test: DSP held, nothing pushes, nothing lifts.
    stand = p.stand_only > 0.5
    phase = jnp.where(stand, DSP, phase)
    pushing = pushing & ~stand
    touchdown = touchdown & ~stand
    changed = changed & ~stand
    # Swing memory on lift-off: the trailing leg (other) becomes the swing leg.
    new_p0 = s.joint_anchor[jnp.asarray(idx.ankle_pitch)[other]]
    return st.replace(
        phase=phase.astype(jnp.int32), stance=stance.astype(jnp.int32),
        step=st.step + touchdown.astype(jnp.int32),
        t_phase=jnp.where(changed, t, st.t_phase),
        t_step=jnp.where(touchdown, t, st.t_step),
        y_step=jnp.where(touchdown, s.torso_com[1], st.y_step),
        pushing=pushing,
        f_push=jnp.where(touchdown, f_next, st.f_push),
        e1=jnp.where(touchdown, e_new, st.e1), e2=jnp.where(touchdown, st.e1, st.e2),
        v_avg=jnp.where(touchdown, v_a, st.v_avg),
        vd_sum=jnp.where(touchdown, 0.0, vd_sum),
        vd_step=jnp.where(touchdown, v_d, st.vd_step),
        step_length=jnp.where(touchdown, length, st.step_length),
        cap_active=jnp.where(touchdown, capped, st.cap_active),
        lip_peak=jnp.where(touchdown, 0.0, jnp.where(in_lip, peak, st.lip_peak)),
        swing_tar0=jnp.where(liftoff, tar_lead, st.swing_tar0),
        swing_p0=jnp.where(liftoff, new_p0, st.swing_p0),
        new_step=touchdown,
    )
