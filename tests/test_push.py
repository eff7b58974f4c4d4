"""Ground-push laws (eq. 3, 5, 6, 8) against numpy references on random inputs."""

import mujoco
import numpy as np
import pytest

from mjx_walk.control import push

rng = np.random.default_rng(1)


def test_eq3_recurrence_equals_eq2():
    kp, kd, T = 120.0, 9.0, 0.5
    k1, k2 = kp, kd / T
    vd = rng.uniform(0.5, 1.0, 50)
    va = vd + rng.normal(0, 0.05, 50)
    f_ref = [80.0]
    f_jax = [80.0]
    for i in range(2, 50):
        e1, e2 = vd[i - 1] - va[i - 1], vd[i - 2] - va[i - 2]
        # eq. (2) with the finite-difference derivatives
        f_ref.append(f_ref[-1] + kp * e1 + kd * ((vd[i - 1] - vd[i - 2]) / T - (va[i - 1] - va[i - 2]) / T))
        f_jax.append(float(push.push_force_update(f_jax[-1], e1, e2, k1, k2)))
    np.testing.assert_allclose(f_jax, f_ref, rtol=1e-4)


def test_eq5_cap_makes_eq4_leading_force_zero():
    for _ in range(20):
        phi, v, m, l = rng.uniform(0.1, 0.8), rng.uniform(0.0, 1.2), 30.0, rng.uniform(0.7, 0.9)
        cap = float(push.push_force_cap(phi, v, m, l))
        ref = (m * 9.81 * np.cos(phi / 2) - m * v**2 / l) / np.cos(phi)
        assert cap == pytest.approx(ref, rel=1e-4)
        assert float(push.leading_leg_force(cap, phi, v, m, l)) == pytest.approx(0.0, abs=1e-2)
        assert cap > 0  # in this range the cap is positive: below it the leading leg stays loaded,
        assert float(push.leading_leg_force(0.9 * cap, phi, v, m, l)) > 0  # ... above it it would pull
        assert float(push.leading_leg_force(1.1 * cap, phi, v, m, l)) < 0


def test_push_floor_f_min_only_raises_what_eq3_and_the_cap_give():
    """f_min (a switch, not the paper's): the push is eq. (2)'s PD (finite differences), capped where
    eq. (4)'s leading-leg force reaches 0 (found from two evaluations of it), and then raised to f_min."""
    kp, kd, T, m = 200.0, 90.0, 0.4, 30.0
    for _ in range(200):
        f_prev, e1, e2 = rng.uniform(0, 150), rng.normal(0, 0.2), rng.normal(0, 0.2)
        phi, v, l, f_min = rng.uniform(0.1, 0.8), rng.uniform(0.0, 1.2), 0.8, rng.choice([0.0, 40.0])
        f_pd = f_prev + kp * e1 + kd * (e1 - e2) / T  # eq. (2), e(i-1) - e(i-2) over one step T
        a0, a1 = (float(push.leading_leg_force(x, phi, v, m, l)) for x in (0.0, 1.0))
        cap = -a0 / (a1 - a0)  # eq. (4) is affine in f: its zero
        want = max(min(f_pd, cap), f_min)
        got, capped = push.push_force_at_touchdown(f_prev, e1, e2, kp, kd / T, f_min, phi, v, m, l)
        assert float(got) == pytest.approx(want, rel=1e-4, abs=1e-3)
        assert bool(capped) == (f_pd > cap)


def test_eq6_direction():
    for _ in range(20):
        p, o = rng.normal(size=3), rng.normal(size=3)
        d = np.asarray(push.push_direction(p.astype(np.float32), o.astype(np.float32)))
        np.testing.assert_allclose(d, (o - p) / np.linalg.norm(o - p), atol=1e-5)


def test_eq8_torques_against_finite_difference_jacobian():
    """-J^T f with J from eq. (7) equals -J_fd^T f for a chain built in MuJoCo."""
    from mjx_walk import robot
    from mjx_walk.sensors import build_index

    m = robot.build_model()
    idx = build_index(m)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    qa = idx.joint_qadr
    d.qpos[qa] += rng.normal(0, 0.2, len(qa))
    mujoco.mj_forward(m, d)
    side = 0
    chain = np.concatenate([[idx.ankle_pitch[side]], idx.hip[side], idx.waist])
    signs = np.array([1, 1, 1, 1, -1, -1, -1.0])
    site = idx.toe_site[side]
    p0 = d.site_xpos[site].copy()
    jid = idx.joint_id[chain]
    jac = np.asarray(push.push_jacobian(p0, d.xaxis[jid], d.xanchor[jid], signs))
    # Finite differences of the foot point expressed in the torso frame (torso = base of the chain).
    def point_in_torso(q):
        d2 = mujoco.MjData(m)
        d2.qpos[:] = q
        mujoco.mj_forward(m, d2)
        R, x = d2.xmat[idx.torso].reshape(3, 3), d2.xpos[idx.torso]
        return R.T @ (d2.site_xpos[site] - x), R
    base, R0 = point_in_torso(d.qpos.copy())
    jfd = np.zeros((3, len(chain)))
    h = 1e-6
    for k, j in enumerate(chain):
        q = d.qpos.copy()
        q[qa[j]] += h
        jfd[:, k] = R0 @ (point_in_torso(q)[0] - base) / h
    np.testing.assert_allclose(jac, jfd, atol=1e-4)
    f = rng.normal(size=3) * 100
    np.testing.assert_allclose(np.asarray(push.push_torques(jac, f)), -jfd.T @ f, atol=1e-2)


def test_push_angle_error():
    f = np.array([0.0, 1.0, 1.0])
    d = np.array([0.0, 0.0, 1.0])
    assert float(push.push_angle_error(f, d)) == pytest.approx(np.pi / 4, abs=1e-5)


def test_docs_gain_table_equals_code():
    """docs/controller.md carries the generated table of default gains; it must match params.py."""
    import pathlib

    from mjx_walk.control.params import markdown_table

    doc = (pathlib.Path(__file__).parent.parent / "docs" / "controller.md").read_text()
    assert markdown_table() in doc


def _unit_directions(seed, n=64):
    """n random unit vectors (float64) and the same in float32, as the controller holds them."""
    d = np.random.default_rng(seed).normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d, np.asarray(d, np.float32)


def test_lateral_cut_direction_against_a_numpy_projection():
    """push_lateral_cut (ours): cut 0 leaves eq. (6)'s direction bitwise; cut c scales its world-X
    part by 1 - c and renormalises (numpy on random directions); cut 1 lies in the sagittal Y-Z
    plane with the same forward-to-up ratio, and the force along it has no lateral part."""
    d, d32 = _unit_directions(7)
    assert np.array_equal(np.asarray(push.lateral_cut_direction(d32, 0.0)), d32)
    for c in (0.25, 0.5, 1.0):
        ref = d * np.array([1.0 - c, 1.0, 1.0])
        ref /= np.linalg.norm(ref, axis=1, keepdims=True)
        got = np.asarray(push.lateral_cut_direction(d32, c))
        np.testing.assert_allclose(got, ref, atol=2e-6)
        np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=2e-6)
    sag = np.asarray(push.lateral_cut_direction(d32, 1.0))
    assert np.all(sag[:, 0] == 0.0)
    np.testing.assert_allclose(sag[:, 1] * d[:, 2], sag[:, 2] * d[:, 1], atol=2e-6)


def test_forward_tilt_direction_is_a_rotation_about_world_x():
    """push_tilt (ours): eq. (6)'s direction turned forward by theta is numpy's rotation matrix
    R_x(-theta) applied to it (random directions); straight up becomes (0, sin theta, cos theta),
    lengths are kept, and theta = 0 leaves the direction bitwise."""
    d, d32 = _unit_directions(11)
    assert np.array_equal(np.asarray(push.forward_tilt_direction(d32, 0.0)), d32)
    for th in (0.05, 0.2, 0.5):
        a = -th
        rx = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(a), -np.sin(a)], [0.0, np.sin(a), np.cos(a)]])
        got = np.asarray(push.forward_tilt_direction(d32, th))
        np.testing.assert_allclose(got, d @ rx.T, atol=2e-6)
        np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=2e-6)
        up = np.asarray(push.forward_tilt_direction(np.array([0.0, 0.0, 1.0], np.float32), th))
        np.testing.assert_allclose(up, [0.0, np.sin(th), np.cos(th)], atol=2e-7)


def test_stall_push_floor_loads_the_trailing_leg_up_to_eq5_and_no_further():
    """push_stall_floor (ours): on random leg angles, speeds and pushes, a stalled step's push with
    share 1 leaves the leading leg exactly unloaded by eq. (4) when f(i) was under the cap, share s
    leaves it (1 - s) of the load f = 0 would; a push already above s x cap, or a step that will get
    over the heel (apex speed >= the threshold), keeps f(i) bitwise; share 0 is off."""
    rng = np.random.default_rng(5)
    m, l = 30.0, 0.75
    for _ in range(50):
        phi, v = rng.uniform(0.05, 0.6), rng.uniform(0.0, 1.2)
        cap = float(push.push_force_cap(phi, v, m, l))
        f = rng.uniform(0.0, 0.9) * cap
        for share in (0.5, 0.8, 1.0):
            raised = float(push.stall_push_floor(np.float32(f), np.float32(cap), 0.05, share, 0.1))
            want = max(f, share * cap)
            assert raised == pytest.approx(want, rel=1e-5)
            f_s = float(push.leading_leg_force(raised, phi, v, m, l))
            f_s0 = float(push.leading_leg_force(0.0, phi, v, m, l))
            if share * cap > f:
                assert f_s == pytest.approx((1.0 - share) * f_s0, rel=1e-4, abs=1e-3)
        f32 = np.float32(f)
        assert push.stall_push_floor(f32, np.float32(cap), 0.1, 1.0, 0.1) == f32  # gets over: unchanged
        assert push.stall_push_floor(f32, np.float32(cap), 0.0, 0.0, 0.1) == f32  # off
        big = np.float32(cap * 1.5)
        assert push.stall_push_floor(big, np.float32(cap), 0.0, 1.0, 0.1) == big  # never lowered
