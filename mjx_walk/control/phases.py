"""Hybrid phase machine of the paper (III-B, IV-A, Fig. 2), switched by sensor events.

SSP on the heel -> SSP on the toe (the load passes to the toe line) -> touchdown of the swing
foot -> LIP (until the leading foot's force passes its peak) -> DSP: the trailing leg pushes
until TAR over the leading heel has risen by ``push_sweep`` since the push began (TAR is the
phase variable) or the trailing foot lifts off (timer
``push_max_time`` only as a guard), then lifts -> its lift-off starts the SSP on the other leg.
STAND (standing still before the manual start) ends into a pushing DSP at ``start_time``.
With the ``stall_repush`` switch (ours, off in the paper's configs) a stalled single support
puts the swing foot back down and re-enters that pushing DSP on the same stance (with
``stall_step`` it is a backward step instead: the re-landed foot becomes the stance, and the
old stance foot lifts without a push); with
``lateral_catch`` (ours, off there too) the swing lands before TAR says so when the lateral
capture point runs past the stance foot.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from mjx_walk.control import push as push_law
from mjx_walk.control import swing as swing_law
from mjx_walk.control.state import (DSP, LIP, PUSH_END_LIFTOFF, PUSH_END_TAR, PUSH_END_TIMER,
                                    PUSH_RUNNING, SSP_HEEL, SSP_TOE, STAND, ControllerState)


def lateral_capture_offset(s, lead):
    """How far the lateral capture point x + vx sqrt(h/g) is past the stance sole toward the swing
    side (m, > 0: outside the stance foot, where the swing foot must catch it; ours)."""
    cp_x = s.com[0] + s.torso_com_vel[0] * jnp.sqrt(jnp.maximum(s.com[2] - s.sole_pos[lead][2], 0.3) / swing_law.G)
    side = jnp.where(lead == 0, 1.0, -1.0)  # X sign of the swing leg's side (the other leg)
    return side * (cp_x - s.sole_pos[lead][0])


def eq5_inputs(s):
    """What eq. (5)'s cap reads now: the leg angle phi (hip midpoint -> soles, rad) and the torso's
    speed v (m/s)."""
    phi = push_law.leg_angle(0.5 * (s.hip_pos[0] + s.hip_pos[1]), s.sole_pos[0], s.sole_pos[1])
    return phi, jnp.linalg.norm(s.torso_com_vel[1:])


def update_phase(p, st: ControllerState, s, t, v_target, tar_lead, swing_s, idx, dt) -> ControllerState:
    """Advance the phase machine one control tick (pure; every branch is a ``jnp.where``)."""
    lead = st.stance
    other = 1 - lead
    f_lead = s.heel_force[lead] + s.toe_force[lead]
    f_other = s.heel_force[other] + s.toe_force[other]
    in_ssp = (st.phase == SSP_HEEL) | (st.phase == SSP_TOE)
    t_in = t - st.t_phase
    vd_sum = st.vd_sum + v_target * dt

    # --- SSP: heel support until the stance foot's load passes to its toe line (latched: one
    # heel -> toe transition per step); touchdown of the swing foot ends the SSP.
    to_toe = (st.phase == SSP_HEEL) & (s.toe_force[lead] > s.heel_force[lead]) & (s.toe_force[lead] > p.f_liftoff)
    sub = jnp.where(to_toe, SSP_TOE, st.phase)
    touchdown = in_ssp & (t_in > p.min_swing_time) & (f_other > p.f_contact) & (swing_s > 0.5)
    # stall_repush (not the paper's): the pendulum will not carry the walker over the stance heel
    # (apex speed under stall_speed, mass centre still behind the heel), so the swing foot goes
    # back down where it is; its contact starts a push from it again, the stance unchanged.
    # stall_step (not the paper's): the same stall makes a backward step instead (see step_back).
    on_stall = (p.stall_repush > 0.5) | (p.stall_step > 0.5)
    y_heel = s.torso_com[1] - s.heel_pos[lead][1]
    v_apex = swing_law.apex_speed(s.torso_com_vel[1], y_heel, s.torso_com[2] - s.heel_pos[lead][2])
    stall = on_stall & in_ssp & ~st.reland & (t_in > p.min_swing_time) & (y_heel < 0.0) & (v_apex < p.stall_speed)
    reland = st.reland | stall
    relanded = on_stall & in_ssp & st.reland & (f_other > p.f_contact)
    # stall_step: the re-landed foot (repush_back behind the mass centre) becomes the stance foot;
    # the double support that follows does not push, and the old stance foot lifts out of it.
    step_back = relanded & (p.stall_step > 0.5)
    re_push = relanded & ~step_back
    # lateral_catch (not the paper's): the lateral capture point (the landing law's) has run past
    # the stance sole toward the swing side by catch_offset: the swing foot lands now (a step).
    cp_off = lateral_capture_offset(s, lead)
    catch_now = ((p.lateral_catch > 0.5) & in_ssp & ~st.catch & ~reland & (t_in > p.min_swing_time)
                 & (cp_off > p.catch_offset))
    catch = st.catch | catch_now
    # swing_hurry_time (not the paper's): the same capture point past hurry_offset makes this
    # swing run on the clock as well as on TAR (swing.hurried_progress), latched until touchdown;
    # hurry_offset < 0 hurries every swing (a clock floor under TAR's phase); hurry_cross > 0 also
    # hurries it when that capture point runs hurry_cross past the stance sole on the far side.
    crossing = (p.hurry_cross > 0.0) & (cp_off < -p.hurry_cross)
    hurry = st.hurry | ((p.swing_hurry_time > 0.0) & in_ssp & ((cp_off > p.hurry_offset) | (p.hurry_offset < 0.0) | crossing))
    touchdown = (touchdown | (in_ssp & st.catch & (t_in > p.min_swing_time) & (f_other > p.f_contact))) \
        & ~st.reland & ~stall

    # Step bookkeeping at touchdown: average speed, then eq. (3) with the eq. (5) cap (push.py);
    # with repush_eq3 a stall_repush re-landing closes a step for eq. (3) too (not counted as a step).
    # A backward step (stall_step) keeps f(i): it closes the stalled step's speed measure (v_a,
    # e(i-1) for eq. (3)'s next difference) without the eq. (3) update, whose jump after the stall
    # launched the next push past the leading foot's load (a flight phase, traced).
    eq3 = touchdown | (re_push & (p.repush_eq3 > 0.5))
    closed = eq3 | step_back
    dt_step = jnp.maximum(t - st.t_step, 1e-3)
    v_a = (s.torso_com[1] - st.y_step) / dt_step
    v_d = vd_sum / dt_step
    e_new = v_d - v_a
    phi, v_now = eq5_inputs(s)
    f_next, capped = push_law.push_force_at_touchdown(
        st.f_push, e_new, st.e1, p.k1, p.k2, p.f_min, phi, v_now, idx.total_mass, idx.leg_length)
    length = jnp.abs(s.heel_pos[other][1] - s.heel_pos[lead][1])

    # --- LIP: from touchdown until the leading foot's force passes its peak.
    in_lip = st.phase == LIP
    peak = jnp.maximum(st.lip_peak, f_lead)
    lip_done = in_lip & (((f_lead < 0.9 * peak) & (t_in > 0.005)) | (t_in > p.lip_max_time))

    # --- STAND: the manual start command at start_time begins the first push.
    start = (st.phase == STAND) & (t >= p.start_time)

    # --- DSP: push until a sensor event ends it (TAR over the leading heel, or the trailing foot
    # unloaded), the timer only as a guard; then the trailing leg lifts, and its lift-off starts
    # the next SSP.
    in_dsp = st.phase == DSP
    pushing_now = in_dsp & st.pushing
    # Step 0 (the push out of STAND) runs until TAR reaches start_push_tar (the mass centre over
    # the leading heel) or, with start_push_sweep > 0, has swept that much since it began; a
    # walking push until TAR has swept push_sweep since it began.
    tar_start = jnp.where(p.start_push_sweep > 0, jnp.minimum(p.start_push_tar, st.tar_push0 + p.start_push_sweep),
                          p.start_push_tar)
    tar_end = jnp.where(st.step == 0, tar_start, st.tar_push0 + p.push_sweep)
    tar_end = jnp.where(st.reland, jnp.maximum(tar_end, p.repush_tar), tar_end)  # a re-push: over the heel
    # push_stall_floor (not the paper's): while the pendulum will not carry the mass centre over the
    # leading heel, TAR's end waits (the raised push goes on; lift-off and the timer still end it).
    held = (p.push_stall_floor > 0.0) & (st.step > 0) & (v_apex < p.push_stall_speed)
    end_tar = (tar_lead >= tar_end) & ~held
    end_lift = (f_other < p.f_liftoff) & (t_in > p.push_min_time)
    end_timer = t_in > p.push_max_time
    push_stop = pushing_now & (end_tar | end_lift | end_timer)
    cause = jnp.where(end_tar, PUSH_END_TAR, jnp.where(end_lift, PUSH_END_LIFTOFF, PUSH_END_TIMER))
    liftoff = in_dsp & ~st.pushing & ((f_other < p.f_liftoff) | (t_in > p.push_max_time + 0.4))

    phase = jnp.where(in_ssp, sub, st.phase)
    phase = jnp.where(touchdown, LIP, phase)
    phase = jnp.where(lip_done | start | relanded, DSP, phase)
    phase = jnp.where(liftoff, SSP_HEEL, phase)
    stance = jnp.where(touchdown | step_back, other, lead)
    changed = touchdown | lip_done | liftoff | start | relanded
    # Pushing flag: on when DSP starts (not after a backward step), off at push_stop.
    pushing = jnp.where(lip_done | start | re_push, True,
                        jnp.where(push_stop | step_back, False, st.pushing))
    # Standing test: DSP held, nothing pushes, nothing lifts.
    stand = p.stand_only > 0.5
    phase = jnp.where(stand, DSP, phase)
    pushing = pushing & ~stand
    touchdown = touchdown & ~stand
    push_stop = push_stop & ~stand
    changed = changed & ~stand
    # Swing memory on lift-off: the trailing leg (other) becomes the swing leg.
    new_p0 = s.joint_anchor[jnp.asarray(idx.ankle_pitch)[other]]
    # A push's end is the change of its end cause from "running": one value (behind a barrier)
    # decides both the stored cause and the end flag. Computed apart, XLA:CPU once set a push's
    # cause without its end flag in the chunked rollout (the metrics missed that push, the
    # frames showed it; tests/test_metrics.py), which a tick-by-tick run did not.
    push_cause = jax.lax.optimization_barrier(jnp.where(
        push_stop, cause, jnp.where(lip_done | start | re_push, PUSH_RUNNING, st.push_cause)).astype(jnp.int32))
    push_end = (st.push_cause == PUSH_RUNNING) & (push_cause != PUSH_RUNNING)
    return st.replace(
        phase=phase.astype(jnp.int32), stance=stance.astype(jnp.int32),
        step=st.step + (touchdown | step_back).astype(jnp.int32),
        t_phase=jnp.where(changed, t, st.t_phase),
        t_step=jnp.where(closed | start, t, st.t_step),
        y_step=jnp.where(closed | start, s.torso_com[1], st.y_step),
        pushing=pushing,
        f_push=jnp.where(eq3, f_next, st.f_push),
        e1=jnp.where(closed, e_new, st.e1),
        v_avg=jnp.where(closed, v_a, st.v_avg),
        vd_sum=jnp.where(closed | start, 0.0, vd_sum),
        vd_step=jnp.where(closed, v_d, st.vd_step),
        step_length=jnp.where(touchdown | step_back, length, st.step_length),
        cap_active=jnp.where(eq3, capped, st.cap_active),
        lip_peak=jnp.where(touchdown, 0.0, jnp.where(in_lip, peak, st.lip_peak)),
        swing_tar0=jnp.where(liftoff, tar_lead, st.swing_tar0),
        swing_p0=jnp.where(liftoff, new_p0, st.swing_p0),
        new_step=touchdown | step_back,
        push_cause=push_cause,
        push_end=push_end,
        push_time=jnp.where(push_end, t_in, st.push_time),
        tar_push0=jnp.where(lip_done | start | re_push, tar_lead, st.tar_push0),
        reland=reland & ~liftoff & ~stand & ~step_back,
        back_step=(st.back_step | step_back) & ~touchdown & ~stand,
        catch=catch & ~touchdown & ~stand,
        hurry=hurry & ~touchdown & ~stand,
    )
