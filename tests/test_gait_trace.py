"""scripts/gait_trace.py's leg-pair check: MuJoCo's distances at given poses (no compilation)."""

import mujoco
import numpy as np

from mjx_walk import config, robot


def _model():
    cfg = config.load(None)
    return cfg, robot.build_model(cfg.robot, cfg.sim.physics())


def test_standing_feet_are_their_capsules_apart(load_script):
    """Standing, the two parallel foot capsules are |dx| - r1 - r2 apart (plain geometry)."""
    gt = load_script("gait_trace")
    cfg, m = _model()
    d = mujoco.MjData(m)
    dist = gt.leg_pair_distances(m, d, robot.standing_qpos(cfg.robot))
    assert dist.shape == (m.npair,) and np.all(dist > 0)
    names = [(m.geom(m.pair_geom1[i]).name, m.geom(m.pair_geom2[i]).name) for i in range(m.npair)]
    k = names.index(("left_foot_col", "right_foot_col"))
    a, b = m.pair_geom1[k], m.pair_geom2[k]
    dx = abs(d.geom_xpos[a][0] - d.geom_xpos[b][0])
    assert np.allclose(d.geom_xpos[a][1:], d.geom_xpos[b][1:])  # side by side, same y and z
    assert abs(dist[k] - (dx - m.geom_size[a][0] - m.geom_size[b][0])) < 1e-9


def test_a_leg_rolled_across_the_other_overlaps(load_script):
    """Rolling one hip far enough inward puts that foot through the other: a negative distance."""
    gt = load_script("gait_trace")
    cfg, m = _model()
    d = mujoco.MjData(m)
    q0 = robot.standing_qpos(cfg.robot)
    adr = m.jnt_qposadr[m.joint("left_hip_roll").id]
    mins = []
    for roll in (-0.25, 0.25):  # one of the two turns the left leg toward the right one
        q = q0.copy()
        q[adr] = roll
        mins.append(gt.leg_pair_distances(m, d, q).min())
    base = gt.leg_pair_distances(m, d, q0).min()
    assert min(mins) < 0.0 < base
    assert max(mins) > base  # the other way moves the legs apart
