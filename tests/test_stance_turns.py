"""scripts/stance_turns.py: the per-stance turn of the loaded stance foot, on a synthetic recording
whose foot headings are built with MuJoCo's own euler -> quaternion conversion."""

import mujoco
import numpy as np

from mjx_walk.control.state import DSP, SSP_HEEL, SSP_TOE


def _quat(yaw, pitch=0.2):
    q = np.zeros(4)
    mujoco.mju_euler2Quat(q, np.array([0.0, pitch, yaw]), "XYZ")  # Rz(yaw) Ry(pitch): a tilted foot
    return q


def test_turn_per_stance_counts_only_the_loaded_single_support(load_script):
    st = load_script("stance_turns")
    # three stances of 10 ticks: step 1 on the left foot (index 0), step 2 on the right, step 3 left
    n, feet = 30, (0, 1)
    step = np.repeat([1, 2, 3], 10)
    stance = np.repeat([0, 1, 0], 10)
    phase = np.tile([SSP_HEEL] * 4 + [SSP_TOE] * 4 + [DSP] * 2, 3)
    yaw = np.zeros((n, 2))
    yaw[:10, 0] = 3.1 + np.linspace(0.0, 0.3, 10)  # left: wraps through pi, 0.3 rad by tick 9
    yaw[10:20, 1] = -np.linspace(0.0, 0.1, 10)    # right: 0.1 rad the other way
    yaw[20:, 0] = 0.5                              # left, still
    yaw[28:, 0] = 1.5                              # a big turn, but in DSP: not counted
    load = np.full((n, 2), 200.0)
    load[5:8, 0] = 0.0                             # left unloaded in the middle of stance 1
    xquat = np.zeros((n, 1, 2, 4))
    for k in range(n):
        for f in range(2):
            xquat[k, 0, f] = _quat(yaw[k, f])
    z = dict(t=np.arange(n)[:, None] * 0.01, phase=phase[:, None], stance=stance[:, None], step=step[:, None],
             xquat=xquat, heel_force=load[:, None] * 0.5, toe_force=load[:, None] * 0.5)
    rows = st.stance_turns(z, 0, feet)
    assert [r[1] for r in rows] == [1, 2]  # the last stance has no touchdown after it in the recording
    # stance 1: loaded SSP ticks 0-4 (the unloaded 5-7 skipped, 8-9 DSP): the turn at tick 4
    np.testing.assert_allclose(rows[0][2], 0.3 * 4 / 9, atol=1e-9)
    np.testing.assert_allclose(rows[1][2], 0.1 * 7 / 9, atol=1e-9)  # ticks 0-7 are SSP
