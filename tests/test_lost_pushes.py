"""scripts/lost_pushes.py on a hand-made recording: the impulse integrates only the commanded frames."""

import numpy as np


def _recording():
    dt = 0.004
    t = np.arange(0.0, 1.2, dt)
    n = len(t)
    step = np.zeros((n, 1), np.int32)
    step[t >= 0.4] = 1
    step[t >= 0.8] = 2
    fd = np.zeros((n, 1))
    fa = np.zeros((n, 1))
    # the first step's push: 100 N commanded for 30 ms and delivered; some force outside the push
    # (impact) that must not count; the second step's push commanded but never delivered
    p1 = (np.arange(n) >= 103) & (np.arange(n) < 110)  # 7 frames: 28 ms
    fd[p1] = 100.0
    fa[p1] = 100.0
    fa[(t >= 0.5) & (t < 0.52)] = 500.0
    fd[(t >= 0.81) & (t < 0.83)] = 100.0
    vs = np.full((n, 1), 1.1)
    vs[t >= 0.8] = 1.0
    return dict(t=t, step=step, v_step=vs, **{"out.f_push_actual": fa, "out.f_des": fd})


def test_step_impulses_count_the_pushing_frames_only(load_script):
    lp = load_script("lost_pushes")
    r = lp.step_pushes(_recording(), 0.0)
    assert r.shape == (1, 4)  # one complete step (0.4 -> 0.8 s); the last one has no successor
    w, t_td, impulse, v_next = r[0]
    assert w == 0 and abs(t_td - 0.4) < 1e-9
    assert abs(impulse - 100.0 * 7 * 0.004) < 1e-6  # 2.8 N s, the 500 N impact left out
    assert v_next == 1.0
