"""Our swing, landing and lateral laws against numpy references."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_walk import robot
from mjx_walk.control import swing
from mjx_walk.control.params import ControllerConfig, to_params
from mjx_walk.sensors import build_index

rng = np.random.default_rng(3)


def test_tar_sign_and_value():
    assert float(swing.tar(np.array([0, 0.1, 1.0]), np.zeros(3))) == pytest.approx(np.arctan2(0.1, 1.0))
    assert float(swing.tar(np.array([0, -0.1, 1.0]), np.zeros(3))) < 0


def test_leg_ik_against_forward_kinematics():
    l1, l2 = 0.35, 0.35
    for _ in range(30):
        roll, pitch, knee = rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.6), rng.uniform(0.15, 1.2)  # (straighter legs hit the reach clip)
        # Forward kinematics of the hip (roll about -y, then pitch about x) and knee (-x).
        def rx(a):
            c, s = np.cos(a), np.sin(a)
            return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
        def rmy(a):
            c, s = np.cos(a), np.sin(a)
            return np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])
        R = rmy(roll) @ rx(pitch)
        ankle = R @ (np.array([0, 0, -l1]) + rx(-knee) @ np.array([0, 0, -l2]))
        r2, p2, k2 = (float(v) for v in swing.leg_ik(ankle, l1, l2))
        np.testing.assert_allclose([r2, p2, k2], [roll, pitch, knee], atol=2e-3)


def test_leg_fk_against_mujoco_kinematics_and_inverse_of_leg_ik():
    """leg_fk: the hip-roll anchor -> ankle-pitch anchor vector in the pelvis frame, as MuJoCo's own
    kinematics of the robot gives it for random hip roll, hip pitch and knee; leg_ik undoes it."""
    import mujoco

    from mjx_walk import robot
    from mjx_walk.sensors import build_index

    m = robot.build_model()
    d = mujoco.MjData(m)
    idx = build_index(m)
    for _ in range(12):
        side = int(rng.integers(2))
        q = robot.standing_qpos().copy()
        roll, pitch, knee = rng.uniform(-0.25, 0.25), rng.uniform(-0.5, 0.5), rng.uniform(0.1, 1.0)
        for j, v in zip((idx.hip[side, 1], idx.hip[side, 2], idx.knee[side]), (roll, pitch, knee)):
            q[idx.joint_qadr[j]] = v
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        hip = d.xanchor[idx.joint_id[idx.hip[side, 1]]]
        ankle = d.xanchor[idx.joint_id[idx.ankle_pitch[side]]]
        want = d.xmat[idx.pelvis].reshape(3, 3).T @ (ankle - hip)
        got = np.asarray(swing.leg_fk(roll, pitch, knee, idx.thigh_length, idx.calf_length))
        np.testing.assert_allclose(got, want, atol=1e-5)
        back = [float(v) for v in swing.leg_ik(got, idx.thigh_length, idx.calf_length)]
        np.testing.assert_allclose(back, [roll, pitch, knee], atol=1e-4)


def test_step_length_and_landing_tar():
    v = np.linspace(0.0, 1.5, 16)
    lengths = np.array([float(swing.step_length(x, 0.1, 0.2)) for x in v])
    assert lengths[0] == pytest.approx(0.1) and np.all(np.diff(lengths) > 0)  # L(0) = l0, grows with v
    assert float(swing.step_length(10.0, 0.1, 0.2)) == pytest.approx(0.8)  # clipped to reach
    assert float(swing.step_length(-1.0, 0.1, 0.2)) == pytest.approx(0.05)
    assert float(swing.landing_tar(0.4, 1.0)) == pytest.approx(np.arctan2(0.2, 1.0))
    # the law's ceiling step_length_max: the law below it, the ceiling above (v where they meet: 0.5)
    capped = np.array([float(swing.step_length(x, 0.1, 0.2, 0.2)) for x in v])
    np.testing.assert_allclose(capped, np.minimum(lengths, 0.2), atol=1e-6)
    assert capped[v < 0.5].max() < 0.2 and np.all(capped[v > 0.5] == pytest.approx(0.2))


def test_swing_progress_and_target():
    assert float(swing.swing_progress(0.1, 0.0, 0.2)) == pytest.approx(0.5)
    assert float(swing.swing_progress(0.5, 0.0, 0.2)) == 1.0
    p0 = np.array([0.1, 0.0, 0.05])
    t0 = np.asarray(swing.swing_target(0.0, p0, 0.2, 0.4, 0.0, 0.05, 0.06))
    t1 = np.asarray(swing.swing_target(1.0, p0, 0.2, 0.4, 0.0, 0.05, 0.06))
    assert t0[:2] == pytest.approx(p0[:2])
    assert t1[:2] == pytest.approx([0.2, 0.4])
    assert t0[2] > 0.05 and t1[2] < 0.05  # lifted at the start, pressed down at the end


def test_cop_roll_torque_saturates_to_foot():
    tau = float(swing.cop_roll_torque(1.0, 0.0, 300.0, 0.04, 1000.0, 0.0))
    assert tau == pytest.approx(0.8 * 300 * 0.04)
    assert float(swing.cop_roll_torque(0.01, 0.0, 300.0, 0.04, 100.0, 0.0)) == pytest.approx(1.0)
    assert float(swing.cop_roll_torque(0.5, 0.0, 0.0, 0.04, 100.0, 0.0)) == 0.0


def test_passing_clearance_holds_the_swing_foot_beside_the_stance_foot():
    """A geometric reference: while the soles overlap fore-aft the target's lateral distance to
    the stance sole (on the swing side) is at least width_min; far fore-aft it is unchanged; in
    between (a 5 cm ramp) it never moves toward the stance foot; Y and Z are never touched."""
    overlap, wmin = 0.135, 0.11
    for _ in range(200):
        side = rng.choice([-1.0, 1.0])
        stance = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-1, 1), 0.0])
        dy = rng.uniform(0.0, 0.3)
        swing_sole = stance + np.array([0.0, rng.choice([-1, 1]) * dy, 0.05])
        target = np.array([stance[0] + side * rng.uniform(-0.05, 0.25), rng.uniform(-1, 1), 0.1])
        out = np.asarray(swing.passing_clearance(target, swing_sole, stance, side, wmin, overlap))
        d_in, d_out = side * (target[0] - stance[0]), side * (out[0] - stance[0])
        np.testing.assert_allclose(out[1:], target[1:], rtol=1e-6)
        assert d_out >= d_in - 1e-6  # (float32)
        if dy <= overlap:
            assert d_out == pytest.approx(max(d_in, wmin), abs=1e-6)
        elif dy >= overlap + 0.05:
            assert d_out == pytest.approx(d_in, abs=1e-6)
        else:
            assert d_out <= max(d_in, wmin) + 1e-6
    for x in (0.01, -0.03, 0.1 + 1e-7):  # width_min 0: off, bit for bit (a crossing target too)
        t = np.array([x, 0.0, 0.1], np.float32)
        off = np.asarray(swing.passing_clearance(t, np.zeros(3), np.full(3, 0.3e-7, np.float32), 1.0, 0.0, overlap))
        np.testing.assert_array_equal(off, t)


def _foot_path(on, side, start, land, stance, wmin, back, overlap, steps=800, rate=8.0, dt=5e-3):
    """A swing sole that tracks its target as a first-order lag (numpy, Euler), the target moving
    from ``start`` to the landing point ``land`` along a smoothstep over the first half, through
    ``uncross_behind`` and ``passing_clearance``: the sole's (x, y) path."""
    p, path = np.array(start, np.float64), []
    for i in range(steps):
        u = min(2.0 * i / steps, 1.0)
        w = u * u * (3.0 - 2.0 * u)
        tgt = np.array([start[0] + (land[0] - start[0]) * w, start[1] + (land[1] - start[1]) * w, 0.1])
        tgt = np.asarray(swing.passing_clearance(tgt, p, stance, side, wmin, overlap), np.float64)
        tgt = np.asarray(swing.uncross_behind(tgt, p, stance, side, wmin, back, on, land[0]), np.float64)
        p = p + rate * dt * (tgt - p)
        path.append(p[:2].copy())
    return np.array(path)


def test_uncross_behind_brings_a_crossed_foot_round_behind_the_stance_foot():
    """A kinematic reference: a foot lifting off behind and across the stance foot (after a
    crossing step), bound for a landing point ahead on its own side. Tracking its target (a lag,
    integrated here), with the law on it never enters the stance sole's box (fore-aft within a
    foot length, laterally within width_min on its own side) and still ends at the landing
    point; with it off it cuts through the box. Off (or a foot already on its side), bitwise."""
    overlap, wmin, back = 0.2, 0.06, 0.25
    stance = np.array([0.35, 0.0, 0.05])
    for side in (1.0, -1.0):
        start = np.array([stance[0] - side * 0.1, -0.3, 0.05])   # 0.1 m across, 0.3 m behind
        land = np.array([stance[0] + side * 0.15, 0.3, 0.05])
        inside = lambda path: (np.abs(path[:, 1] - stance[1]) < overlap) & (side * (path[:, 0] - stance[0]) < wmin)
        on = _foot_path(True, side, start, land, stance, wmin, back, overlap)
        off = _foot_path(False, side, start, land, stance, wmin, back, overlap)
        assert not inside(on).any()
        np.testing.assert_allclose(on[-1], land[:2], atol=5e-3)
        assert inside(off).any()
    t = np.array([0.31, 0.2, 0.1], np.float32)
    cases = ((False, [0.2, -0.3, 0.0], 0.5), (True, [0.45, -0.3, 0.0], 0.5), (True, [0.2, 0.1, 0.0], 0.5),
             (True, [0.2, -0.3, 0.0], 0.36))  # off; on its side; level with the stance sole; landing across
    for on, sole, x_land in cases:
        out = np.asarray(swing.uncross_behind(t, np.array(sole, np.float32), stance.astype(np.float32), 1.0, wmin,
                                              back, on, np.float32(x_land)))
        np.testing.assert_array_equal(out, t)


def _pendulum_over(v0, y0, h, stiff, dt=1e-5, t_max=3.0):
    """Integrate an inverted pendulum from (y0, v0) (numpy, semi-implicit Euler): the speed when the
    mass centre passes over the pivot, or 0 if it falls back first. ``stiff``: a rigid leg of
    length sqrt(h^2 + y0^2) (theta'' = g/l sin theta) instead of the linear one (y'' = g/h y)."""
    g = 9.81
    if stiff:
        l = np.hypot(h, y0)
        th, om = np.arcsin(y0 / l), v0 / (l * np.cos(np.arcsin(y0 / l)))
        for _ in range(int(t_max / dt)):
            om += g / l * np.sin(th) * dt
            th += om * dt
            if th >= 0.0:
                return om * l  # at theta = 0 the speed is horizontal
            if om <= 0.0:
                return 0.0
        return 0.0
    y, v = y0, v0
    for _ in range(int(t_max / dt)):
        v += g / h * y * dt
        y += v * dt
        if y >= 0.0:
            return v
        if v <= 0.0:
            return 0.0
    return 0.0


@pytest.mark.parametrize("stiff", [False, True])
def test_apex_speed_against_integrated_pendulum(stiff):
    """apex_speed predicts the speed over the pivot that integrating the pendulum gives, and 0
    where it falls back; for a stiff leg to first order (within 4 % at y/h up to 0.15)."""
    rng = np.random.default_rng(3)
    h = 1.0
    for _ in range(12):
        y0 = -rng.uniform(0.02, 0.15)
        v0 = rng.uniform(0.05, 0.9)
        ref = _pendulum_over(v0, y0, h, stiff)
        got = float(swing.apex_speed(v0, y0, h))
        if ref == 0.0:
            assert got == 0.0 or got < 0.05, (v0, y0, got)
        elif stiff:
            assert got == pytest.approx(ref, rel=0.04, abs=0.02), (v0, y0)
        else:
            assert got == pytest.approx(ref, rel=2e-3, abs=2e-3), (v0, y0)
    assert float(swing.apex_speed(-0.3, 0.05, h)) == 0.0  # moving backward: no apex ahead
    assert float(swing.apex_speed(0.4, 0.1, h)) == pytest.approx(0.4)  # over the foot: the speed now
    assert float(swing.apex_speed(0.4, -1e-6, h)) == pytest.approx(0.4, abs=1e-6)  # continuous at y = 0


def test_step_speed_blend_is_off_bitwise_at_zero():
    """Weight 0 reads v_avg exactly; 1 the apex speed; in between the blend; clipped to [0, 1]."""
    v_avg, v_apex = np.float32(0.7131), np.float32(0.2)
    assert float(swing.step_speed(v_avg, v_apex, 0.0)) == float(v_avg)
    assert float(swing.step_speed(v_avg, v_apex, 1.0)) == pytest.approx(0.2)
    assert float(swing.step_speed(v_avg, v_apex, 0.5)) == pytest.approx(0.5 * (0.7131 + 0.2))
    assert float(swing.step_speed(v_avg, v_apex, 3.0)) == pytest.approx(0.2)


def test_reach_depth_starts_where_the_swing_phase_ends():
    """reach_depth is 0 while swing_progress < 1 and grows by reach_per_rad per rad of TAR after."""
    rng = np.random.default_rng(11)
    for _ in range(200):
        tar0, span, sweep = rng.uniform(-0.3, 0.0), rng.uniform(0.0, 0.4), rng.uniform(0.05, 0.2)
        tar_land, tar_now, k = tar0 + span, tar0 + rng.uniform(-0.1, 0.8), rng.uniform(0.0, 1.0)
        s = float(swing.swing_progress(tar_now, tar0, tar_land, sweep))
        depth = float(swing.reach_depth(tar_now, tar0, tar_land, sweep, k))
        raw = (tar_now - tar0) / max(span, sweep)  # the unclipped phase
        if raw <= 1.0:
            assert depth == 0.0 and s <= 1.0
        else:
            assert s == 1.0
            assert depth == pytest.approx(k * (raw - 1.0) * max(span, sweep), rel=1e-4, abs=1e-7)
        # reach_dead d: the reach starts d rad of TAR past the sweep's end; 0 is the law above, bit for bit
        d = rng.uniform(0.0, 0.2)
        past = max(raw - 1.0, 0.0) * max(span, sweep)  # rad of TAR past the sweep's end
        assert float(swing.reach_depth(tar_now, tar0, tar_land, sweep, k, d)) == pytest.approx(
            k * max(past - d, 0.0), rel=1e-4, abs=1e-7)
        assert float(swing.reach_depth(tar_now, tar0, tar_land, sweep, k, 0.0)) == depth
    z0 = swing.swing_target(1.0, jnp.zeros(3), 0.0, 0.3, 0.0, 0.07, 0.08)
    z1 = swing.swing_target(1.0, jnp.zeros(3), 0.0, 0.3, 0.0, 0.07, 0.08, reach=0.02)
    assert float(z0[2]) == pytest.approx(0.06) and float(z1[2] - z0[2]) == pytest.approx(-0.02)
    mid = swing.swing_target(0.5, jnp.zeros(3), 0.0, 0.3, 0.0, 0.07, 0.08, reach=0.02)
    assert np.array_equal(np.asarray(mid), np.asarray(swing.swing_target(0.5, jnp.zeros(3), 0.0, 0.3, 0.0, 0.07, 0.08)))


@pytest.fixture(scope="module")
def airborne_ssp():
    """The robot held 5 cm above the floor (no contact: the phase stays), the left (stance) leg
    behind the mass centre as late in a single support, the right (swing) leg ahead and bent."""
    import mujoco
    from mujoco import mjx
    from mjx_walk.sensors import read_sensors
    m = robot.build_model(robot.RobotParams(), robot.PhysicsParams(self_collision=False))
    idx = build_index(m)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qpos[idx.joint_qadr[idx.hip[0, 2]]] -= 0.25
    d.qpos[idx.joint_qadr[idx.knee[0]]] += 0.5  # a stance sole higher than the swing leg's straight reach
    d.qpos[idx.joint_qadr[idx.knee[1]]] += 0.4  # the right (swing) leg bent, clear of its reach limit
    d.qpos[idx.joint_qadr[idx.hip[1, 2]]] += 0.3
    d.qpos[2] += 0.05
    mujoco.mj_forward(m, d)
    mx = mjx.put_model(m, impl="jax")
    s = jax.jit(lambda dx: read_sensors(idx, mx, dx))(mjx.put_data(m, d, impl="jax"))
    return m, d, idx, s


def _swing_ankle_target(scene, reach, tar0):
    """The controller's swing-leg joint targets (from its PD torques at zero velocity) put through MuJoCo's kinematics: the right ankle, m."""
    import mujoco
    from mjx_walk.control.controller import control_step
    from mjx_walk.control.state import SSP_HEEL, initial_state
    m, d, idx, s = scene
    kp = 1.0  # tau = kp (q_d - q) at qd = 0, far from the torque limits
    cfg = dataclasses.replace(ControllerConfig(), swing_reach=reach, kp_swing=kp, kd_swing=0.0)
    st = initial_state(150.0, stance=0, phase=SSP_HEEL).replace(
        swing_tar0=jnp.float32(tar0), v_avg=jnp.float32(0.7), step=jnp.int32(4),
        swing_p0=jnp.asarray(d.xanchor[idx.joint_id[idx.ankle_pitch[1]]], jnp.float32))
    out, st2 = jax.jit(lambda p, st, s: control_step(p, st, s, jnp.float32(5.0), jnp.float32(0.7), idx, 1e-3))(
        to_params(cfg), st, s)
    assert int(st2.phase) == SSP_HEEL and int(st2.stance) == 0
    tau = np.asarray(out.ctrl)
    d2 = mujoco.MjData(m)
    d2.qpos[:] = d.qpos
    for j in (idx.hip[1, 1], idx.hip[1, 2], idx.knee[1]):
        d2.qpos[idx.joint_qadr[j]] += tau[j] / kp
    mujoco.mj_kinematics(m, d2)
    return d2.xanchor[idx.joint_id[idx.ankle_pitch[1]]].copy(), float(out.swing_s)


def test_swing_reach_lowers_the_ankle_past_the_landing_tar_in_mujoco(airborne_ssp):
    """swing_reach on: past the swing's end the commanded leg (MuJoCo kinematics) puts the ankle
    lower by reach x TAR past the end; before the end, and with the switch off, nothing changes."""
    m, d, idx, s = airborne_ssp
    p = ControllerConfig()
    tar = float(swing.tar(s.torso_com, s.heel_pos[0]))
    h = float(s.torso_com[2] - s.heel_pos[0][2])
    tar_land = float(swing.landing_tar(swing.step_length(0.7, p.step_length0, p.step_length_gain,
                                                         p.step_length_max), h))
    tar0 = tar_land - 0.3  # the sweep ended at tar_land; TAR is past it by tar - tar_land
    past = tar - tar_land
    assert past > 0.03, past
    a_off, s_off = _swing_ankle_target(airborne_ssp, 0.0, tar0)
    for reach in (0.05, 0.1):
        a_on, s_on = _swing_ankle_target(airborne_ssp, reach, tar0)
        assert s_off == s_on == 1.0
        assert a_on[2] - a_off[2] == pytest.approx(-reach * past, rel=0.05)
        assert np.hypot(*(a_on - a_off)[:2]) < 1e-3
    # before the sweep's end (s < 1): bitwise the same with the switch on
    tar0 = tar - 0.06  # the sweep (>= swing_min_sweep, 0.12 rad) ends after TAR now
    b_off, s1 = _swing_ankle_target(airborne_ssp, 0.0, tar0)
    b_on, s2 = _swing_ankle_target(airborne_ssp, 0.1, tar0)
    assert s1 == s2 and s1 < 1.0 and np.array_equal(b_off, b_on)


def test_hurried_progress_runs_on_the_clock_only_when_hurried():
    """A hurried swing's phase is the later of TAR's and the clock's (t / hurry_time, clipped);
    unhurried, or with the switch off (0 s), it is TAR's, bit for bit."""
    for _ in range(100):
        s_tar, t, T = rng.uniform(0, 1), rng.uniform(0, 0.6), rng.uniform(0.1, 0.4)
        want = max(s_tar, min(t / T, 1.0))
        assert float(swing.hurried_progress(s_tar, t, True, T)) == pytest.approx(want, rel=1e-6)
        assert float(swing.hurried_progress(s_tar, t, False, T)) == np.float32(s_tar)
        assert float(swing.hurried_progress(s_tar, t, True, 0.0)) == np.float32(s_tar)


def test_step_capture_lands_where_the_integrated_pendulum_gets_over():
    """step_capture = k: the sagittal landing point is at most k v sqrt(h/g) ahead of the mass
    centre. A linear inverted pendulum (integrated here) pivoting on that point carries the mass
    centre over it for k < 1 and stops short for k > 1 (k = 1 is the capture point); a landing
    short of the cap is left alone, 0 is off bit for bit, and the cap never puts the foot nearer
    the stance ankle than the law's floor."""
    p = to_params(ControllerConfig(step_length0=0.3, step_length_gain=0.0))  # the law asks for 0.3 m
    com = jnp.array([0.0, 0.0, 0.85])
    ankle_y = -0.1
    for v in (0.15, 0.3, 0.6):
        over = {}
        for k in (0.8, 1.2):
            pk = dataclasses.replace(p, step_capture=jnp.float32(k))
            _, y = swing.landing_point(com, jnp.array([0.0, v, 0.0]), 0.3, v, v, 1.0, 0.0, pk, 0.0, ankle_y)
            y_cap = k * v * np.sqrt(0.85 / 9.81)
            assert float(y) == pytest.approx(min(ankle_y + 0.3, max(y_cap, ankle_y + swing.STEP_FLOOR)), abs=1e-6)
            over[k] = _pendulum_over(v, -(float(y) - float(com[1])), 0.85, stiff=False) > 0.0
        assert over[0.8] and not over[1.2], (v, over)
    _, y_off = swing.landing_point(com, jnp.array([0.0, 0.15, 0.0]), 0.3, 0.15, 0.15, 1.0, 0.0, p, 0.0, ankle_y)
    assert float(y_off) == pytest.approx(ankle_y + 0.3)  # off: the law's step
    slow = dataclasses.replace(p, step_capture=jnp.float32(0.8))
    _, y_stop = swing.landing_point(com, jnp.array([0.0, 0.0, 0.0]), 0.3, 0.0, 0.0, 1.0, 0.0, slow, 0.0, ankle_y)
    assert float(y_stop) == pytest.approx(0.0)  # stopped: under the mass centre
    behind = jnp.array([0.0, -0.2, 0.85])  # the mass centre behind the stance ankle
    _, y_floor = swing.landing_point(behind, jnp.array([0.0, 0.1, 0.0]), 0.3, 0.1, 0.1, 1.0, 0.0, slow, 0.0, ankle_y)
    assert float(y_floor) == pytest.approx(ankle_y + swing.STEP_FLOOR)  # the law's floor, not behind it


def test_landing_after_a_backward_step_is_at_least_half_a_step_ahead_of_the_mass_centre():
    """stall_step's swing (``after_back_step``): with the stance ankle 0.25 m behind the mass
    centre, the law's point (ankle + 0.2 m) lies behind it, so the landing moves to half a step
    (0.1 m) ahead of it; a law point already farther ahead is kept, and off it is the law's."""
    p = to_params(ControllerConfig(step_length0=0.2, step_length_gain=0.0))
    com, vel = jnp.array([0.0, 0.5, 0.85]), jnp.array([0.0, 0.2, 0.0])
    land = lambda ankle_y, back: float(swing.landing_point(com, vel, 0.2, 0.2, 0.2, 1.0, 0.0, p, 0.0, ankle_y,
                                                           after_back_step=back)[1])
    assert land(0.25, False) == pytest.approx(0.45)  # the law: ankle + L, behind the mass centre
    assert land(0.25, True) == pytest.approx(0.6)  # mass centre + L / 2
    assert land(0.5, True) == pytest.approx(0.7) == land(0.5, False)  # already ahead: unchanged


def test_put_down_target_with_repush_back_is_a_backward_step_whose_push_points_forward():
    """A foot put down before TAR says so: at the lateral landing point, 1 cm below the floor,
    sagittally where the ankle is; with repush_back = d > 0 at least d behind the mass centre, so
    eq. (6)'s P -> O direction from that foot leans forward by atan(d / h) (numpy geometry), while
    an ankle already further back stays where it is, and d = 0 is the old law bit for bit."""
    from mjx_walk.control import push
    com = np.array([0.03, 1.2, 0.85])
    for ankle_y, d in ((1.25, 0.15), (1.18, 0.1), (1.0, 0.1), (1.25, 0.0)):
        t = np.asarray(swing.put_down_target(0.1, ankle_y, com[1], 0.0, 0.08, d))
        want_y = min(ankle_y, com[1] - d) if d > 0 else ankle_y
        np.testing.assert_allclose(t, [0.1, want_y, 0.07], atol=1e-7)
        if d > 0:
            sole = np.array([t[0], t[1], 0.0])
            u = np.asarray(push.push_direction(jnp.asarray(sole), jnp.asarray(com)))
            lean = np.arctan2(u[1], u[2])  # forward lean of P -> O, rad
            assert lean >= np.arctan2(d, com[2]) - 1e-6
    off = swing.put_down_target(0.1, 1.25, com[1], 0.0, 0.08)
    assert np.array_equal(np.asarray(off), np.asarray(swing.put_down_target(0.1, 1.25, com[1], 0.0, 0.08, 0.0)))


def test_step_width_narrows_with_target_speed_only_above_width_speed0():
    """width_per_speed = k: the lateral landing point sits as a plain step_width of
    max(w - k max(v - v0, 0), 0) would put it (numpy on random inputs), for either swing side;
    at or below width_speed0, and with k = 0, it is the unscheduled law bit for bit."""
    base = to_params(ControllerConfig(step_width=0.041, width_speed0=1.0,
                                      step_width_min=-1.0, step_width_max=1.0))  # no clip
    r = np.random.default_rng(11)
    for _ in range(20):
        com = jnp.asarray(r.uniform([-0.1, 0.0, 0.8], [0.1, 2.0, 0.95]), jnp.float32)
        vel = jnp.asarray(r.uniform([-0.3, 0.3, -0.1], [0.3, 1.3, 0.1]), jnp.float32)
        v_t, k, side = float(r.uniform(0.3, 3.0)), float(r.uniform(0.01, 0.06)), float(r.choice([-1.0, 1.0]))
        on = dataclasses.replace(base, width_per_speed=jnp.float32(k))
        want_w = max(0.041 - k * max(v_t - 1.0, 0.0), 0.0)
        plain = dataclasses.replace(base, step_width=jnp.float32(want_w))
        x_on, _ = swing.landing_point(com, vel, 0.3, v_t, v_t, side, 0.0, on, 0.05, 0.5)
        x_ref, _ = swing.landing_point(com, vel, 0.3, v_t, v_t, side, 0.0, plain, 0.05, 0.5)
        assert float(x_on) == pytest.approx(float(x_ref), abs=1e-6)
        x_off, _ = swing.landing_point(com, vel, 0.3, v_t, v_t, side, 0.0, base, 0.05, 0.5)
        if v_t <= 1.0:
            assert float(x_on) == float(x_off)
        else:
            assert side * (float(x_off) - float(x_on)) == pytest.approx(0.041 - want_w, abs=1e-6)
    slow = dataclasses.replace(base, width_per_speed=jnp.float32(0.035))
    assert float(swing.step_width_at(slow, 0.69)) == float(base.step_width)
    assert float(swing.step_width_at(slow, 1.2)) == pytest.approx(0.041 - 0.007, abs=1e-7)


def test_uncross_width_holds_only_a_sole_across_the_stance_sole():
    """``start`` (``uncross_width``): with 0, a swing sole behind the stance sole and merely narrow
    (0 < d < width_min to its own side) keeps its target bitwise; one across it (d < 0) is held a
    foot length + 5 cm behind the stance sole, out at the landing point's X, as with the default
    (start = width_min). Numbers worked by hand: stance sole at x 0.35, y 0; back 0.25 m."""
    wmin, back = np.float32(0.06), np.float32(0.25)
    stance = np.array([0.35, 0.0, 0.05], np.float32)
    t = np.array([0.40, 0.2, 0.1], np.float32)
    for side in (1.0, -1.0):
        x_land = np.float32(0.35 + side * 0.15)
        narrow = np.array([0.35 + side * 0.03, -0.3, 0.05], np.float32)   # 3 cm to its own side
        across = np.array([0.35 - side * 0.05, -0.3, 0.05], np.float32)   # 5 cm across
        held = np.array([x_land, -0.25, 0.1], np.float32)
        for start, sole, want in ((None, narrow, held), (np.float32(0.0), narrow, t),
                                  (None, across, held), (np.float32(0.0), across, held),
                                  (np.float32(1.0), narrow, held)):
            out = np.asarray(swing.uncross_behind(t, sole, stance, side, wmin, back, True, x_land, start))
            np.testing.assert_array_equal(out, want)


def _apex_over_next_heel(v0, y0, h, length, dt=1e-5, t_max=6.0):
    """Integrate a linear inverted pendulum about the stance pivot (y'' = g/h y) until the mass
    centre is half a step ahead of it (a symmetric touchdown), then about the next heel a step
    ahead until the mass centre passes over it: the speed there, m/s, or 0 if it falls back."""
    g = 9.81
    y, v = y0, v0
    pivot_next = False
    for _ in range(int(t_max / dt)):
        v += g / h * y * dt
        y += v * dt
        if not pivot_next and y >= 0.5 * length:
            y -= length  # now ahead of the next heel
            pivot_next = True
        if pivot_next and y >= 0.0:
            return v
        if v <= 0.0:
            return 0.0
    return 0.0


def test_stall_widening_follows_the_integrated_pendulums_speed_over_the_next_heel():
    """stall_widen = w: the extra width is w (1 - v_next / v_stall) clipped to [0, w], where v_next
    is the speed over the next heel that the integrated pendulum gives for a symmetric stance
    (touchdown halfway between the feet), whatever the step length; 0 (exactly) when off;
    landing_point moves the lateral target out by it, toward the swing side."""
    r = np.random.default_rng(5)
    h, w, v_stall = 0.8, 0.1, 0.25
    seen_partial = seen_full = 0
    for _ in range(16):
        y0 = float(r.uniform(-0.12, 0.12))
        v0 = float(r.uniform(0.1, 0.7))
        length = float(r.uniform(0.3, 0.4))
        v_next = _apex_over_next_heel(v0, y0, h, length)
        want = w * min(max(1.0 - v_next / v_stall, 0.0), 1.0)
        got = float(swing.stall_widening(v0, y0, h, w, v_stall))
        assert got == pytest.approx(want, abs=2e-3), (v0, y0, length, v_next)
        seen_partial += 0.0 < want < w
        seen_full += want == w
    assert seen_partial and seen_full  # the draws cover the ramp and the full widening
    assert float(swing.stall_widening(0.1, 0.1, h, 0.0, v_stall)) == 0.0  # off
    p = to_params(ControllerConfig(step_width_min=-1.0, step_width_max=1.0))
    com, vel = jnp.array([0.02, 1.0, 0.85]), jnp.array([0.1, 0.3, 0.0])
    for side in (-1.0, 1.0):
        x0, y0_ = swing.landing_point(com, vel, 0.3, 0.3, 0.3, side, 0.0, p, 0.05, 0.9)
        x1, y1_ = swing.landing_point(com, vel, 0.3, 0.3, 0.3, side, 0.0, p, 0.05, 0.9, 0.07)
        assert side * (float(x1) - float(x0)) == pytest.approx(0.07, abs=1e-6)
        assert float(y1_) == float(y0_)
