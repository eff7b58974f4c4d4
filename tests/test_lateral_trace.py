"""scripts/lateral_trace.py: the capture point against an integrated linear inverted pendulum, and
the rows it reads from a synthetic recording."""

import numpy as np


def test_capture_point_is_where_a_lip_comes_to_rest(load_script):
    """A LIP (x'' = g/z x about the foot at 0) started at the capture point's mirror stops over the
    foot: from x0 with vx0 = -x0 sqrt(g/z), i.e. capture point 0, it converges to x = 0."""
    lt = load_script("lateral_trace")
    z, g = 1.0, 9.81
    for x0 in (0.1, -0.05):
        vx0 = -x0 * np.sqrt(g / z)
        assert abs(lt.capture_point(x0, vx0, z)) < 1e-12
        x, v, dt = x0, vx0, 1e-4
        for _ in range(15000):  # 1.5 s, semi-implicit Euler
            v += g / z * x * dt
            x += v * dt
        assert abs(x) < 0.03 * abs(x0) and abs(v) < 0.1 * abs(vx0)
        # a little faster and the same pendulum runs away past the foot
        x, v = x0, 1.1 * vx0
        for _ in range(15000):
            v += g / z * x * dt
            x += v * dt
        assert np.sign(x) == -np.sign(x0) and abs(x) > abs(x0)


def test_rows_read_the_walker_the_stance_and_the_past_distance(load_script):
    lt = load_script("lateral_trace")
    n, nb = 21, 11
    t = np.linspace(0.0, 1.0, n)
    com = np.zeros((n, 2, 3))
    com[:, 1, 0] = 0.3 * t  # walker 1 drifts +X at 0.3 m/s
    com[:, 1, 2] = 1.0
    xpos = np.zeros((n, 2, nb, 3))
    xpos[:, 1, 7, 0] = -0.1  # left foot
    xpos[:, 1, 10, 0] = 0.1
    zz = {"t": np.stack([t, t], 1), "torso_com": com, "xpos": xpos,
          "stance": np.zeros((n, 2), int), "phase": np.zeros((n, 2), int), "out.swing_s": np.zeros((n, 2))}
    rows = lt.lateral_rows(zz, 1, 0.2, 0.6, 0.1, (7, 10))
    assert [round(r["t"], 2) for r in rows] == [0.2, 0.3, 0.4, 0.5, 0.6]
    r = rows[0]
    cp = 0.06 + 0.3 * np.sqrt(1.0 / 9.81)
    assert r["stance"] == "L" and abs(r["cp_x"] - cp) < 1e-9
    assert abs(r["past"] - (cp + 0.1)) < 1e-9  # left stance: past the left sole toward +X
    assert r["left_x"] == -0.1 and r["right_x"] == 0.1
