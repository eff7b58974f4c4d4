"""Orientation laws (eq. 14-22) against numpy references."""

import numpy as np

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
