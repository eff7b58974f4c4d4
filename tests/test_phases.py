"""The hybrid phase machine (phases.update_phase) under scripted sensor sequences.

Each test builds sensor readings by hand (no physics), steps the machine, and checks the phase
it reaches, the step bookkeeping, the push-end cause, and the eq. (3) / eq. (5) wiring at
touchdown against a numpy reference written from the paper's formulas.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_walk import robot
from mjx_walk.control import phases
from mjx_walk.control.params import ControllerConfig, to_params
from mjx_walk.control.state import (DSP, LIP, PUSH_END_LIFTOFF, PUSH_END_TAR, PUSH_END_TIMER,
                                    PUSH_RUNNING, SSP_HEEL, SSP_TOE, STAND, initial_state)
from mjx_walk.sensors import Sensors, build_index

DT = 0.001


@pytest.fixture(scope="module")
def idx():
    return build_index(robot.build_model())


def sensors(**kw):
    """Readings of a robot standing at the origin (left foot ahead by 0.2 m), overridden by ``kw``."""
    f32 = lambda x: jnp.asarray(x, jnp.float32)
    base = dict(
        q=np.zeros(21), qd=np.zeros(21), torso_R=np.eye(3), torso_omega=np.zeros(3),
        torso_com=[0.0, 0.0, 1.05], torso_com_vel=[0.0, 0.7, 0.0], upper_com=[0.0, 0.0, 1.05],
        pelvis_R=np.eye(3), pelvis_omega=np.zeros(3), pelvis_com=[0.0, 0.0, 0.85],
        waist_pos=[0.0, 0.0, 0.9], hip_pos=[[-0.075, 0.0, 0.8], [0.075, 0.0, 0.8]],
        com=[0.0, 0.0, 0.9], heel_pos=[[-0.075, 0.1, 0.0], [0.075, -0.1, 0.0]],
        toe_pos=[[-0.075, 0.2, 0.0], [0.075, 0.0, 0.0]], sole_pos=[[-0.075, 0.15, 0.0], [0.075, -0.05, 0.0]],
        foot_R=np.stack([np.eye(3)] * 2), heel_force=[0.0, 0.0], toe_force=[0.0, 0.0],
        foot_force=np.zeros((2, 3)), cop=[[-0.075, 0.15, 0.0], [0.075, -0.05, 0.0]],
        joint_axis=np.zeros((21, 3)), joint_anchor=np.zeros((21, 3)), leg_gap=1.0)
    base.update(kw)
    return Sensors(**{k: f32(v) for k, v in base.items()})


def params(**kw):
    return to_params(dataclasses.replace(ControllerConfig(), **kw))


_STEP = {}


def run(p, st, s, t, idx, tar=-0.1, swing_s=0.0, v_target=0.7):
    if id(idx) not in _STEP:  # one compilation per index (the index is static data)
        _STEP[id(idx)] = jax.jit(lambda p, st, s, t, v, tar, sw: phases.update_phase(p, st, s, t, v, tar, sw, idx, DT))
    f = jnp.float32
    return _STEP[id(idx)](p, st, s, f(t), f(v_target), f(tar), f(swing_s))


def test_ssp_heel_then_toe_latched(idx):
    p = params()
    st = initial_state(100.0)  # SSP_HEEL on the left leg
    st = run(p, st, sensors(heel_force=[200.0, 0.0], toe_force=[50.0, 0.0]), 0.01, idx)
    assert int(st.phase) == SSP_HEEL
    st = run(p, st, sensors(heel_force=[80.0, 0.0], toe_force=[150.0, 0.0]), 0.02, idx)
    assert int(st.phase) == SSP_TOE
    # the heel loaded again does not take the machine back: one heel -> toe transition per step
    st = run(p, st, sensors(heel_force=[200.0, 0.0], toe_force=[20.0, 0.0]), 0.03, idx)
    assert int(st.phase) == SSP_TOE


def test_touchdown_needs_time_phase_and_force(idx):
    p = params(min_swing_time=0.15, f_contact=30.0)
    s_loaded = sensors(heel_force=[0.0, 50.0], toe_force=[200.0, 0.0])
    st0 = initial_state(100.0)
    assert int(run(p, st0, s_loaded, 0.10, idx, swing_s=0.9).phase) != LIP  # too early
    assert int(run(p, st0, s_loaded, 0.20, idx, swing_s=0.4).phase) != LIP  # swing not done
    light = sensors(heel_force=[0.0, 20.0], toe_force=[200.0, 0.0])
    assert int(run(p, st0, light, 0.20, idx, swing_s=0.9).phase) != LIP  # swing foot not loaded
    st = run(p, st0, s_loaded, 0.20, idx, swing_s=0.9)
    assert int(st.phase) == LIP and int(st.stance) == 1 and int(st.step) == 1 and bool(st.new_step)


def test_eq3_and_eq5_wiring_at_touchdown(idx):
    """f(i) = f(i-1) + (k1+k2) e(i-1) - k2 e(i-2), capped by eq. (5) with phi, v at touchdown."""
    k1, k2, f_prev = 150.0, 30.0, 120.0
    p = params(k1=k1, k2=k2, f_min=0.0)
    e_before = 0.05  # e(i-2), left by the previous touchdown
    st = initial_state(f_prev).replace(e1=jnp.float32(e_before), y_step=jnp.float32(-0.35),
                                       t_step=jnp.float32(0.0))
    s = sensors(heel_force=[0.0, 50.0], toe_force=[200.0, 0.0], torso_com=[0.0, 0.0, 1.05])
    t = 0.5  # the torso moved 0.35 m in 0.5 s: v_a = 0.7; target 0.8 for the whole step
    vd_sum = 0.8 * (t - DT)
    st = st.replace(vd_sum=jnp.float32(vd_sum))
    out = run(p, st, s, t, idx, swing_s=0.9, v_target=0.8)
    v_a = 0.35 / t
    v_d = (vd_sum + 0.8 * DT) / t
    e_last = v_d - v_a
    f_ref = f_prev + (k1 + k2) * e_last - k2 * e_before
    # eq. (5) from the leg angle (hip midpoint to the soles) and the torso speed
    hip = np.array([0.0, 0.0, 0.8])
    a, b = np.array([-0.075, 0.15, 0.0]) - hip, np.array([0.075, -0.05, 0.0]) - hip
    phi = np.arccos(a @ b / np.linalg.norm(a) / np.linalg.norm(b))
    m, l, v = idx.total_mass, idx.leg_length, 0.7
    cap = (m * 9.81 * np.cos(phi / 2) - m * v**2 / l) / np.cos(phi)
    assert f_ref < cap
    assert float(out.f_push) == pytest.approx(f_ref, rel=1e-4)
    assert float(out.e1) == pytest.approx(e_last, rel=1e-4)  # becomes e(i-2) of the next step
    assert not bool(out.cap_active)
    big = run(params(k1=5000.0, k2=0.0), st, s, t, idx, swing_s=0.9, v_target=0.8)
    assert float(big.f_push) == pytest.approx(cap, rel=1e-4) and bool(big.cap_active)


def test_lip_ends_when_the_reaction_passes_its_peak(idx):
    p = params()
    st = initial_state(100.0).replace(phase=jnp.int32(LIP), t_phase=jnp.float32(0.0))
    for t, f in ((0.002, 300.0), (0.004, 500.0), (0.006, 480.0)):
        st = run(p, st, sensors(heel_force=[f, 0.0], toe_force=[0.0, 200.0]), t, idx, tar=-0.12)
        assert int(st.phase) == LIP
    st = run(p, st, sensors(heel_force=[400.0, 0.0], toe_force=[0.0, 200.0]), 0.008, idx, tar=-0.12)
    assert int(st.phase) == DSP and bool(st.pushing) and int(st.push_cause) == PUSH_RUNNING
    assert float(st.tar_push0) == pytest.approx(-0.12)


def _pushing(t0=0.0, tar0=-0.12, step=3):
    return initial_state(100.0).replace(phase=jnp.int32(DSP), pushing=jnp.asarray(True), step=jnp.int32(step),
                                        t_phase=jnp.float32(t0), tar_push0=jnp.float32(tar0))


@pytest.mark.parametrize("sweep,tar0", [(0.03, -0.12), (0.06, -0.12), (0.05, 0.07)])
def test_push_ends_on_the_tar_event(idx, sweep, tar0):
    """The push ends once TAR has swept push_sweep since it began, whatever TAR's sign then."""
    p = params(push_sweep=sweep)
    s = sensors(heel_force=[300.0, 50.0], toe_force=[0.0, 150.0])
    end = tar0 + sweep
    st = run(p, _pushing(tar0=tar0), s, 0.001, idx, tar=tar0 + 0.001)  # just begun: keeps pushing
    assert bool(st.pushing)
    st = run(p, _pushing(tar0=tar0), s, 0.05, idx, tar=end - 0.005)
    assert bool(st.pushing)
    st = run(p, st, s, 0.06, idx, tar=end + 0.005)
    assert not bool(st.pushing) and int(st.push_cause) == PUSH_END_TAR and bool(st.push_end)
    assert float(st.push_time) == pytest.approx(0.06)
    assert int(st.phase) == DSP  # the trailing leg lifts next; the SSP starts on its lift-off


def test_the_start_push_runs_until_the_mass_centre_is_over_the_leading_heel(idx):
    """Step 0 (the push out of STAND) ends on start_push_tar, not on push_sweep."""
    p = params(push_sweep=0.03, start_push_tar=0.0)
    s = sensors(heel_force=[300.0, 50.0], toe_force=[0.0, 150.0])
    st = run(p, _pushing(step=0), s, 0.05, idx, tar=-0.02)  # past the walking sweep, not over the heel
    assert bool(st.pushing)
    st = run(p, st, s, 0.06, idx, tar=0.001)
    assert not bool(st.pushing) and int(st.push_cause) == PUSH_END_TAR


@pytest.mark.parametrize("tar0", [-0.12, -0.02])
def test_start_push_sweep_ends_the_start_push_on_whichever_tar_event_comes_first(idx, tar0):
    """With start_push_sweep > 0, step 0's push ends once TAR has swept that much since it began
    (tar0 -0.12: the sweep comes first, at -0.098) or reaches start_push_tar (tar0 -0.02: the heel
    comes first, at 0), both ending on the TAR event; later steps keep push_sweep."""
    p = params(push_sweep=0.03, start_push_tar=0.0, start_push_sweep=0.022)
    s = sensors(heel_force=[300.0, 50.0], toe_force=[0.0, 150.0])
    end = min(0.0, tar0 + 0.022)
    st = run(p, _pushing(step=0, tar0=tar0), s, 0.05, idx, tar=end - 0.002)
    assert bool(st.pushing)
    st = run(p, st, s, 0.06, idx, tar=end + 0.002)
    assert not bool(st.pushing) and int(st.push_cause) == PUSH_END_TAR
    # a walking push (step 3) with the same TAR keeps its own sweep (0.03)
    assert bool(run(p, _pushing(step=3, tar0=-0.12), s, 0.05, idx, tar=-0.12 + 0.025).pushing)


def test_push_ends_on_the_trailing_liftoff_after_min_time(idx):
    p = params(push_min_time=0.02, f_liftoff=10.0)
    unloaded = sensors(heel_force=[300.0, 0.0], toe_force=[0.0, 5.0])
    assert bool(run(p, _pushing(), unloaded, 0.01, idx).pushing)  # too early to count
    st = run(p, _pushing(), unloaded, 0.03, idx)
    assert not bool(st.pushing) and int(st.push_cause) == PUSH_END_LIFTOFF


def test_push_ends_on_the_timer_guard(idx):
    p = params(push_max_time=0.3)
    s = sensors(heel_force=[300.0, 50.0], toe_force=[0.0, 150.0])
    assert bool(run(p, _pushing(), s, 0.29, idx).pushing)
    st = run(p, _pushing(), s, 0.31, idx)
    assert not bool(st.pushing) and int(st.push_cause) == PUSH_END_TIMER


def test_trailing_liftoff_starts_the_ssp(idx):
    p = params()
    st = _pushing().replace(pushing=jnp.asarray(False))
    st = run(p, st, sensors(heel_force=[300.0, 0.0], toe_force=[0.0, 30.0]), 0.2, idx, tar=-0.02)
    assert int(st.phase) == DSP
    st = run(p, st, sensors(heel_force=[300.0, 0.0], toe_force=[0.0, 2.0]), 0.21, idx, tar=-0.01)
    assert int(st.phase) == SSP_HEEL and int(st.stance) == 0
    assert float(st.swing_tar0) == pytest.approx(-0.01)


def test_stand_until_the_manual_start(idx):
    p = params(start_time=0.5)
    st = initial_state(200.0, phase=STAND)
    s = sensors(heel_force=[150.0, 150.0], toe_force=[50.0, 50.0])
    st = run(p, st, s, 0.3, idx)
    assert int(st.phase) == STAND and not bool(st.pushing)
    st = run(p, st, s, 0.5, idx, tar=-0.1)
    assert int(st.phase) == DSP and bool(st.pushing) and float(st.tar_push0) == pytest.approx(-0.1)
    assert float(st.t_step) == pytest.approx(0.5)  # the first step's average speed counts from here


def test_stall_repush_puts_the_swing_foot_down_and_pushes_from_it_on_the_same_stance(idx):
    """stall_repush: an SSP whose pendulum will not get over the stance heel (apex speed 0 by the
    orbital energy, numbers below) sets reland, no touchdown is taken; the swing foot's contact
    then starts a pushing DSP with the stance unchanged and no step counted, and the push runs
    until TAR reaches repush_tar; the lift-off returns to SSP_HEEL on the same leg. Off: nothing
    of it (the same sensors leave the machine in SSP)."""
    # left stance (heel at y = 0.1), torso mass centre 0.1 m behind it at 0.2 m/s, h = 1.05 m:
    # v^2 = 0.04 < g/h y^2 = 0.0934, so it will not get over
    slow = dict(torso_com=[0.0, 0.0, 1.05], torso_com_vel=[0.0, 0.2, 0.0], heel_force=[250.0, 0.0])
    st0 = initial_state(100.0).replace(t_phase=jnp.float32(0.0))
    off = run(params(), st0, sensors(**slow), 0.3, idx)
    assert int(off.phase) == SSP_HEEL and not bool(off.reland)
    p = params(stall_repush=1.0, stall_speed=0.08, repush_tar=0.04, min_swing_time=0.15, f_contact=30.0)
    st = run(p, st0, sensors(**slow), 0.3, idx)
    assert int(st.phase) == SSP_HEEL and bool(st.reland) and int(st.stance) == 0
    # fast enough to get over (v^2 = 0.49 > 0.0934): no stall
    fast = run(p, st0, sensors(**{**slow, "torso_com_vel": [0.0, 0.7, 0.0]}), 0.3, idx)
    assert not bool(fast.reland)
    # the swing (right) foot touches: a pushing DSP on the same stance, not a step
    down = sensors(**{**slow, "heel_force": [250.0, 60.0]})
    st = run(p, st, down, 0.35, idx, swing_s=0.3)
    assert int(st.phase) == DSP and bool(st.pushing) and int(st.stance) == 0
    assert int(st.step) == 0 and not bool(st.new_step) and int(st.push_cause) == PUSH_RUNNING
    # the push goes on past push_sweep until TAR reaches repush_tar
    st = run(p, st, down, 0.40, idx, tar=float(st.tar_push0) + p.push_sweep + 0.001)
    assert bool(st.pushing)
    st = run(p, st, down, 0.45, idx, tar=0.041)
    assert not bool(st.pushing) and int(st.push_cause) == PUSH_END_TAR
    # lift-off of the re-pushing foot: SSP on the same leg, reland cleared
    st = run(p, st, sensors(**{**slow, "heel_force": [250.0, 0.0]}), 0.50, idx, tar=0.05)
    assert int(st.phase) == SSP_HEEL and int(st.stance) == 0 and not bool(st.reland)


def test_stall_step_makes_the_stalled_swing_a_backward_step_that_becomes_the_stance(idx):
    """stall_step: the stall of stall_repush (numbers worked out there: v^2 = 0.04 < g/h y^2 =
    0.0934) latches reland; the swing (right) foot's contact is then a step: the stance passes to
    it, a step is counted, the double support that follows does not push (push_cause unchanged),
    and f(i) is kept while the stalled step's speed measure closes (v_a from the bookkeeping,
    numbers below; e(i-1) = v_d - v_a for eq. (3)'s next difference). The old stance foot's
    lift-off then starts SSP_HEEL on the new stance with back_step set, which the next touchdown
    clears. Needs repush_back > 0 (refused by name otherwise)."""
    slow = dict(torso_com=[0.0, 0.0, 1.05], torso_com_vel=[0.0, 0.2, 0.0], heel_force=[250.0, 0.0])
    st0 = initial_state(100.0).replace(t_phase=jnp.float32(0.0), t_step=jnp.float32(0.0),
                                       y_step=jnp.float32(-0.12), push_cause=jnp.asarray(PUSH_END_TAR, jnp.int32))
    vd_sum = 0.7 * (0.4 - DT)
    st0 = st0.replace(vd_sum=jnp.float32(vd_sum))
    p = params(stall_step=1.0, repush_back=0.15, stall_speed=0.08, min_swing_time=0.15, f_contact=30.0)
    st = run(p, st0, sensors(**slow), 0.3, idx)
    assert int(st.phase) == SSP_HEEL and bool(st.reland) and int(st.stance) == 0 and int(st.step) == 0
    down = sensors(**{**slow, "heel_force": [250.0, 60.0]})
    st = run(p, st.replace(vd_sum=jnp.float32(vd_sum)), down, 0.4, idx, swing_s=0.3)
    assert int(st.phase) == DSP and not bool(st.pushing) and int(st.stance) == 1
    assert int(st.step) == 1 and bool(st.new_step) and bool(st.back_step) and not bool(st.reland)
    assert int(st.push_cause) == PUSH_END_TAR and not bool(st.push_end)
    assert float(st.f_push) == pytest.approx(100.0)
    v_a = (0.0 - (-0.12)) / 0.4  # 0.3 m/s since the last touchdown
    assert float(st.v_avg) == pytest.approx(v_a, rel=1e-4)
    assert float(st.e1) == pytest.approx((vd_sum + 0.7 * DT) / 0.4 - v_a, rel=1e-4)
    assert float(st.t_step) == pytest.approx(0.4) and float(st.y_step) == pytest.approx(0.0)
    # the old stance (left) foot unloads: SSP_HEEL on the right leg, the back step still marked
    up = sensors(**{**slow, "heel_force": [0.0, 250.0]})
    st = run(p, st, up, 0.45, idx)
    assert int(st.phase) == SSP_HEEL and int(st.stance) == 1 and bool(st.back_step)
    # its touchdown (the left foot, past half its swing) is an ordinary step: back_step cleared
    st = run(p, st, sensors(**{**slow, "heel_force": [60.0, 250.0]}), 0.7, idx, swing_s=0.8)
    assert int(st.phase) == LIP and int(st.stance) == 0 and int(st.step) == 2 and not bool(st.back_step)
    # stall_repush's own re-landing is unchanged by the new code path: the same stance, a push
    rp = params(stall_repush=1.0, repush_back=0.15, stall_speed=0.08, min_swing_time=0.15, f_contact=30.0)
    r = run(rp, run(rp, st0, sensors(**slow), 0.3, idx), down, 0.4, idx, swing_s=0.3)
    assert int(r.stance) == 0 and bool(r.pushing) and int(r.step) == 0 and not bool(r.back_step)
    with pytest.raises(ValueError, match="stall_step needs repush_back"):
        ControllerConfig(stall_step=1.0).validate()


def test_lateral_catch_lands_before_tar_says_so(idx):
    """lateral_catch: with the lateral capture point (x + vx sqrt(h/g)) past the stance sole toward
    the swing side by more than catch_offset, the swing is latched to land now; its contact is a
    touchdown (stance changes, a step counted) though the TAR phase s is under 0.5. Inside the
    offset, or with the switch off, the same contact is no touchdown."""
    # left stance, sole at x = -0.075; the swing (right) leg is on +X. Mass centre at x = 0.0,
    # 0.9 m up, moving +X at 0.3 m/s: capture point 0.0 + 0.3 sqrt(0.9 / 9.81) = 0.0909 m,
    # 0.166 m past the stance sole.
    drift = dict(com=[0.0, 0.0, 0.9], torso_com_vel=[0.3, 0.7, 0.0], heel_force=[250.0, 0.0])
    st0 = initial_state(100.0).replace(t_phase=jnp.float32(0.0))
    p = params(lateral_catch=1.0, catch_offset=0.12, min_swing_time=0.15, f_contact=30.0)
    st = run(p, st0, sensors(**drift), 0.3, idx, swing_s=0.2)
    assert bool(st.catch) and int(st.phase) == SSP_HEEL
    wide = run(params(lateral_catch=1.0, catch_offset=0.2, min_swing_time=0.15), st0, sensors(**drift), 0.3, idx)
    assert not bool(wide.catch)  # 0.166 m < 0.2 m
    off = run(params(min_swing_time=0.15), st0, sensors(**drift), 0.3, idx)
    assert not bool(off.catch)
    contact = sensors(**{**drift, "heel_force": [250.0, 60.0]})
    st = run(p, st, contact, 0.32, idx, swing_s=0.2)
    assert int(st.phase) == LIP and int(st.stance) == 1 and int(st.step) == 1 and not bool(st.catch)
    assert int(run(params(min_swing_time=0.15), st0, contact, 0.32, idx, swing_s=0.2).phase) == SSP_HEEL


def test_swing_hurry_latches_on_the_lateral_capture_point_until_touchdown(idx):
    """swing_hurry_time: the same capture point as lateral_catch (0.166 m past the stance sole
    here, worked out by hand) past hurry_offset latches ``hurry`` in the single support; inside
    the offset or with the switch off it stays clear; the touchdown clears it."""
    drift = dict(com=[0.0, 0.0, 0.9], torso_com_vel=[0.3, 0.7, 0.0], heel_force=[250.0, 0.0])
    st0 = initial_state(100.0).replace(t_phase=jnp.float32(0.0))
    p = params(swing_hurry_time=0.25, hurry_offset=0.15, min_swing_time=0.15, f_contact=30.0)
    st = run(p, st0, sensors(**drift), 0.05, idx, swing_s=0.1)
    assert bool(st.hurry) and int(st.phase) == SSP_HEEL and not bool(st.catch)
    assert not bool(run(params(swing_hurry_time=0.25, hurry_offset=0.17), st0, sensors(**drift), 0.05, idx).hurry)
    assert not bool(run(params(hurry_offset=0.15), st0, sensors(**drift), 0.05, idx).hurry)  # off
    back = sensors(**{**drift, "torso_com_vel": [-0.3, 0.7, 0.0]})  # the capture point back inside
    assert bool(run(p, st, back, 0.1, idx, swing_s=0.4).hurry)  # latched
    contact = sensors(**{**drift, "heel_force": [250.0, 60.0]})
    st = run(p, st, contact, 0.2, idx, swing_s=0.8)
    assert int(st.phase) == LIP and int(st.stance) == 1 and not bool(st.hurry)
    # hurry_offset < 0: every swing, the capture point anywhere (here 0.1 m inside the stance sole)
    inside = sensors(**{**drift, "com": [-0.2, 0.0, 0.9], "torso_com_vel": [0.0, 0.7, 0.0]})
    assert bool(run(params(swing_hurry_time=0.5, hurry_offset=-1.0), st0, inside, 0.05, idx).hurry)
    assert not bool(run(params(swing_hurry_time=0.5, hurry_offset=0.0), st0, inside, 0.05, idx).hurry)


def test_repush_eq3_closes_a_step_for_eq3_at_the_re_landing(idx):
    """stall_repush with repush_eq3: the re-landing updates f(i) by eq. (3) from the speed error
    since the last touchdown (numpy reference from the paper's formula; below eq. (5)'s cap here),
    and the step's speed bookkeeping restarts there, with no step counted. Without repush_eq3 the
    re-push keeps f(i-1)."""
    k1, k2, f_prev, e_before = 150.0, 30.0, 100.0, 0.02
    slow = dict(torso_com=[0.0, 0.03, 1.05], torso_com_vel=[0.0, 0.2, 0.0], heel_force=[250.0, 0.0])
    base = dict(stall_repush=1.0, stall_speed=0.08, min_swing_time=0.15, f_contact=30.0, k1=k1, k2=k2, f_min=0.0)
    st0 = initial_state(f_prev).replace(t_phase=jnp.float32(0.0), t_step=jnp.float32(0.0),
                                        y_step=jnp.float32(-0.1), e1=jnp.float32(e_before), reland=jnp.asarray(True))
    vd_sum = 0.7 * (0.4 - DT)
    st0 = st0.replace(vd_sum=jnp.float32(vd_sum))
    down = sensors(**{**slow, "heel_force": [250.0, 60.0]})
    on = run(params(**base, repush_eq3=1.0), st0, down, 0.4, idx, swing_s=0.3)
    off = run(params(**base), st0, down, 0.4, idx, swing_s=0.3)
    assert int(on.phase) == DSP and bool(on.pushing) and int(on.stance) == 0 and int(on.step) == 0
    v_a = (0.03 - (-0.1)) / 0.4  # 0.325 m/s since the last touchdown
    e_last = (vd_sum + 0.7 * DT) / 0.4 - v_a
    assert float(on.f_push) == pytest.approx(f_prev + (k1 + k2) * e_last - k2 * e_before, rel=1e-4)
    assert float(on.e1) == pytest.approx(e_last, rel=1e-4) and not bool(on.cap_active)
    assert float(on.t_step) == pytest.approx(0.4) and float(on.y_step) == pytest.approx(0.03)
    assert float(off.f_push) == pytest.approx(f_prev) and float(off.t_step) == 0.0


def test_hurry_cross_hurries_the_swing_when_the_capture_point_runs_past_the_far_side(idx):
    """hurry_cross: left stance, sole at x = -0.075 m, the swing (right) leg on +X. Mass centre at
    x = -0.1, 0.9 m up, moving -X at 0.3 m/s: capture point -0.1 - 0.3 sqrt(0.9 / 9.81) = -0.1909 m,
    0.116 m past the stance sole on its far side (worked out by hand), where only a crossing step
    catches it. hurry_cross 0.1 latches the hurry, 0.12 does not, 0 (off) does not; the toward-swing
    trigger (hurry_offset) does not see it."""
    far = dict(com=[-0.1, 0.0, 0.9], torso_com_vel=[-0.3, 0.7, 0.0], heel_force=[250.0, 0.0])
    st0 = initial_state(100.0).replace(t_phase=jnp.float32(0.0))
    hurry = lambda **kw: bool(run(params(swing_hurry_time=0.25, min_swing_time=0.15, **kw), st0, sensors(**far), 0.05, idx).hurry)
    assert hurry(hurry_offset=1.0, hurry_cross=0.1)
    assert not hurry(hurry_offset=1.0, hurry_cross=0.12)
    assert not hurry(hurry_offset=0.15, hurry_cross=0.0)
    assert not bool(run(params(hurry_cross=0.1), st0, sensors(**far), 0.05, idx).hurry)  # swing_hurry_time 0: off
    # the toward-swing side (0.166 m past it) is not a crossing: hurry_cross alone leaves it
    drift = dict(com=[0.0, 0.0, 0.9], torso_com_vel=[0.3, 0.7, 0.0], heel_force=[250.0, 0.0])
    assert not bool(run(params(swing_hurry_time=0.25, hurry_offset=1.0, hurry_cross=0.05), st0, sensors(**drift), 0.05, idx).hurry)
