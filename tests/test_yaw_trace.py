"""scripts/yaw_trace.py: the heading of a quaternion against MuJoCo's own rotation matrix, and the
series it reads from a recording."""

import mujoco
import numpy as np


def test_quat_yaw_matches_mujocos_rotation_matrix(load_script):
    yt = load_script("yaw_trace")
    rng = np.random.default_rng(7)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    want = []
    for qi in q:
        r = np.zeros(9)
        mujoco.mju_quat2Mat(r, qi)
        r = r.reshape(3, 3)
        want.append(np.arctan2(r[1, 0], r[0, 0]))  # heading of the body's x axis
    np.testing.assert_allclose(yt.quat_yaw(q), want, atol=1e-12)


def test_yaw_series_reads_pelvis_and_feet_of_the_walker(load_script, tmp_path):
    yt = load_script("yaw_trace")
    n, nb = 5, 11
    yaw = np.linspace(-0.5, 0.5, n)
    quat = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], axis=-1)  # about z
    qpos = np.zeros((n, 2, 28))
    qpos[:, 1, 3:7] = quat  # walker 1's root
    xquat = np.zeros((n, 2, nb, 4))
    xquat[..., 0] = 1.0
    xquat[:, 1, 7] = quat[::-1]  # left foot turns the other way
    np.savez(tmp_path / "trajectory.npz", t=np.arange(n)[:, None] * 1e-3, qpos=qpos, xquat=xquat,
             heel_force=np.ones((n, 2, 2)) * 30.0, toe_force=np.ones((n, 2, 2)) * 40.0)
    t, pel, lf, rf, l_load, r_load = yt.yaw_series(str(tmp_path), walker=1, feet=(7, 10))
    np.testing.assert_allclose(pel, yaw, atol=1e-12)
    np.testing.assert_allclose(lf, yaw[::-1], atol=1e-12)
    np.testing.assert_allclose(rf, 0.0, atol=1e-12)
    np.testing.assert_allclose(l_load, 70.0)
