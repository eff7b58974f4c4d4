"""The controller's own state: phase, stance side, step index and per-step memory."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from mjx_walk.tree import pytree

# Phases of the hybrid machine (paper III-B, Fig. 2), plus STAND: standing still before the
# manual start (both feet down, no push), which ends into a pushing DSP at the start time.
SSP_HEEL, SSP_TOE, LIP, DSP, STAND = 0, 1, 2, 3, 4
PHASE_NAMES = ("ssp_heel", "ssp_toe", "lip", "dsp", "stand")

# Why the last push ended (ControllerState.push_cause).
PUSH_RUNNING, PUSH_END_TAR, PUSH_END_LIFTOFF, PUSH_END_TIMER = 0, 1, 2, 3
PUSH_CAUSES = ("running", "tar", "liftoff", "timer")


@pytree
class ControllerState:
    """Per-walker controller memory (all arrays; SI units)."""

    phase: jax.Array  # int32, one of SSP_HEEL, SSP_TOE, LIP, DSP, STAND
    stance: jax.Array  # int32, 0 left / 1 right: support leg in SSP, leading leg in LIP/DSP
    step: jax.Array  # int32, step index i (touchdowns so far)
    t_phase: jax.Array  # time the current phase began, s
    t_step: jax.Array  # time of the last touchdown, s
    y_step: jax.Array  # torso mass-centre Y at the last touchdown, m
    pushing: jax.Array  # bool, trailing leg pushing (DSP)
    f_push: jax.Array  # f(i), desired push magnitude of this step, N
    e1: jax.Array  # v_d(i-1) - v_a(i-1) of the last finished step (e(i-2) at the next touchdown), m/s
    v_avg: jax.Array  # v_a of the last finished step, m/s
    vd_sum: jax.Array  # integral of target speed over this step, m
    vd_step: jax.Array  # v_d of the last finished step (mean target over it), m/s
    step_length: jax.Array  # last step length, m
    cap_active: jax.Array  # bool, eq. (5) cap limited f(i) this step
    lip_peak: jax.Array  # peak leading-foot force in the landing impact, N
    swing_tar0: jax.Array  # TAR at the start of the swing, rad
    swing_p0: jax.Array  # (3,) swing ankle position at the start of the swing, m
    new_step: jax.Array  # bool, a touchdown happened this tick
    push_cause: jax.Array  # int32, why the last push ended (PUSH_END_*; PUSH_RUNNING while pushing)
    push_end: jax.Array  # bool, a push ended this tick
    push_time: jax.Array  # duration of the last finished push, s
    tar_push0: jax.Array  # TAR over the leading heel when the push began, rad
    reland: jax.Array  # bool, stall_repush: the swing foot is being put back down behind, then re-pushes
    back_step: jax.Array  # bool, stall_step: this swing follows a backward step (lands at least half a step ahead of the mass centre)
    catch: jax.Array  # bool, lateral_catch: the swing foot is going down now at the lateral landing point (a step)
    hurry: jax.Array  # bool, swing_hurry_time: this swing runs on the clock too (the lateral capture point ran past hurry_offset)
    q_hold: jax.Array  # (nu,) standing pose held in STAND (stand_hold_kp > 0), joint angles, rad
    yaw_td: jax.Array  # mu_adapt: heading of the stance (leading) foot at its touchdown, rad
    slip_seen: jax.Array  # bool, mu_adapt: this stance's foot has already turned past yaw_slip_turn
    mu_share: jax.Array  # mu_adapt: the friction the yaw cap assumes, as a share of the model's mu (1 when off)


def initial_state(f_init, t0=0.0, stance=0, phase=SSP_HEEL, q_hold=None) -> ControllerState:
    """Start in ``phase`` (SSP_HEEL: single support, swing about to begin; STAND: standing) on ``stance`` (0 left).

    ``q_hold``: the standing pose (nu,) held in STAND by the joint-hold option (zeros(21) if None).
    """
    z = jnp.zeros((), jnp.float32)
    return ControllerState(
        phase=jnp.asarray(phase, jnp.int32), stance=jnp.asarray(stance, jnp.int32),
        step=jnp.asarray(0, jnp.int32), t_phase=z + t0, t_step=z + t0, y_step=z,
        pushing=jnp.asarray(False), f_push=jnp.asarray(f_init, jnp.float32), e1=z,
        v_avg=z, vd_sum=z, vd_step=z, step_length=z, cap_active=jnp.asarray(False), lip_peak=z,
        swing_tar0=z, swing_p0=jnp.zeros(3, jnp.float32), new_step=jnp.asarray(False),
        push_cause=jnp.asarray(PUSH_RUNNING, jnp.int32), push_end=jnp.asarray(False), push_time=z,
        tar_push0=z, reland=jnp.asarray(False), back_step=jnp.asarray(False), catch=jnp.asarray(False), hurry=jnp.asarray(False),
        q_hold=jnp.zeros(21, jnp.float32) if q_hold is None else jnp.asarray(q_hold, jnp.float32),
        yaw_td=z, slip_seen=jnp.asarray(False), mu_share=z + 1.0,
    )
