"""Orientation laws (eq. 14-22) against numpy references."""

import dataclasses

import numpy as np
import pytest

from mjx_walk.control import posture

rng = np.random.default_rng(2)
G = np.array([0, 0, -9.81])


def test_eq15_field_torque():
    for _ in range(20):
        o, w = rng.normal(size=3), rng.normal(size=3)
        k, m = rng.uniform(1, 4), 15.0
        got = np.asarray(posture.virtual_field_torque(k, m, o.astype(np.float32), w.astype(np.float32)))
        np.testing.assert_allclose(got, k * m * np.cross(w - o, G), rtol=1e-4, atol=1e-3)


def test_eq15_field_with_kvf_1_cancels_gravity():
    o = np.array([0.0, 0.05, 0.3])  # torso mass centre leaning forward of the waist
    w = np.zeros(3)
    tau = np.asarray(posture.virtual_field_torque(1.0, 15.0, o, w))
    gravity_about_w = np.cross(o - w, 15.0 * G)
    np.testing.assert_allclose(tau + gravity_about_w, 0, atol=1e-4)
    assert tau[0] > 0  # restoring: pitch back about +x


def test_eq20_gravity_compensation():
    o, p, h = rng.normal(size=(3, 3))
    got = np.asarray(posture.pelvis_gravity_torque(15.0, o, 5.0, p, h))
    np.testing.assert_allclose(got, 15 * np.cross(h - o, G) + 5 * np.cross(h - p, G), rtol=1e-4, atol=1e-3)


def test_eq14_tracking_pd():
    r = np.eye(3)
    w = rng.normal(size=3)
    got = np.asarray(posture.tracking_torque(r, r, w, 100.0, 10.0))
    np.testing.assert_allclose(got, -10.0 * w, rtol=1e-5)


def test_eq17_eq22_joint_maps():
    axes = np.array([[0, 0, 1.0], [0, -1.0, 0], [1.0, 0, 0]])
    tau = rng.normal(size=3)
    wj = np.asarray(posture.waist_joint_torques(axes, tau))
    np.testing.assert_allclose(axes.T @ wj, tau, atol=1e-4)  # torque on the torso (child)
    hj = np.asarray(posture.hip_joint_torques(axes, tau))
    np.testing.assert_allclose(axes.T @ hj, -tau, atol=1e-4)  # pelvis is the hip's parent


def test_torso_lean_schedule_and_its_direction():
    """``lean_per_speed`` (ours): the lean is torso_pitch below lean_speed0 and off (bitwise), its
    slope above it is lean_per_speed (finite differences), it is continuous at lean_speed0, and the
    eq. (11) reference it builds tilts the torso's z axis toward +Y, the walking direction (MuJoCo's
    own axis-angle rotation as the reference)."""
    from mjx_walk.control.frames import euler_zmyx_matrix

    for _ in range(20):
        pitch0, per, v0 = rng.uniform(-0.05, 0.1), rng.uniform(0.1, 1.0), rng.uniform(0.5, 1.2)
        for v in rng.uniform(0.0, v0 - 1e-3, size=5):
            assert float(posture.torso_lean(np.float32(v), np.float32(pitch0), np.float32(per), np.float32(v0))) \
                == np.float32(pitch0)
            assert float(posture.torso_lean(np.float32(v + 1.0), np.float32(pitch0), np.float32(0.0), np.float32(v0))) \
                == np.float32(pitch0)
        lean = lambda v: float(posture.torso_lean(np.float64(v), pitch0, per, v0))
        v, h = v0 + rng.uniform(0.05, 0.5), 1e-3
        np.testing.assert_allclose((lean(v + h) - lean(v - h)) / (2 * h), per, rtol=1e-3)
        np.testing.assert_allclose(lean(v0 + 1e-6), pitch0, atol=1e-5)
    r_d = np.asarray(euler_zmyx_matrix(0.0, 0.0, -posture.torso_lean(1.3, 0.0, 0.4, 1.0)), np.float64)
    np.testing.assert_allclose(r_d, mujoco_rot(0.4 * 0.3), atol=1e-6)  # 0.12 rad at 0.3 m/s above


def test_push_lean_band_slope_and_its_place_in_the_reference():
    """``lean_per_push`` (ours): no lean at or below lean_push0 and none when off (0, bit for bit);
    its slope in the band is lean_per_push (finite differences); it saturates at lean_push_max; and
    the controller's eq. (11) reference adds it to the lean_per_speed schedule."""
    from types import SimpleNamespace

    from mjx_walk.control.controller import desired_lean
    from mjx_walk.control.params import ControllerConfig

    for _ in range(20):
        per, f0, top = rng.uniform(5e-4, 5e-3), rng.uniform(100.0, 250.0), rng.uniform(0.05, 0.4)
        lean = lambda f, k=per: float(posture.push_lean(np.float64(f), k, f0, top))
        for f in rng.uniform(0.0, f0, size=5):
            assert lean(f) == 0.0
            assert lean(f + 500.0, 0.0) == 0.0  # off
        f = f0 + rng.uniform(0.1, 0.9) * top / per  # inside the band
        h = 0.5  # N (float32 arithmetic; the band edges are >= 1 N away)
        np.testing.assert_allclose((lean(f + h) - lean(f - h)) / (2 * h), per, rtol=1e-3)
        np.testing.assert_allclose(lean(f0 + 2.0 * top / per), top, rtol=1e-6)
    p = ControllerConfig(lean_per_speed=0.4, lean_speed0=1.0, torso_pitch=0.02)
    for f_push in (0.0, 150.0, 400.0):
        st = SimpleNamespace(f_push=np.float32(f_push))
        base = float(posture.torso_lean(np.float32(1.2), p.torso_pitch, p.lean_per_speed, p.lean_speed0))
        assert float(desired_lean(p, st, np.float32(1.2))) == base  # off: the schedule, bit for bit
        on = dataclasses.replace(p, lean_per_push=0.002, lean_push0=170.0, lean_push_max=0.3)
        np.testing.assert_allclose(float(desired_lean(on, st, np.float32(1.2))),
                                   base + min(max(0.002 * (f_push - 170.0), 0.0), 0.3), atol=1e-6)
    with pytest.raises(ValueError, match="lean_push_max"):
        ControllerConfig(lean_per_push=0.002, lean_push_max=0.7).validate()


def mujoco_rot(theta):
    """MuJoCo's rotation by -theta about +X: a torso leaning theta (rad) toward +Y."""
    import mujoco

    quat, mat = np.zeros(4), np.zeros(9)
    mujoco.mju_axisAngle2Quat(quat, np.array([1.0, 0.0, 0.0]), -theta)
    mujoco.mju_quat2Mat(mat, quat)
    r = mat.reshape(3, 3)
    np.testing.assert_allclose(r[:, 2], [0.0, np.sin(theta), np.cos(theta)], atol=1e-12)  # z toward +Y
    return r
