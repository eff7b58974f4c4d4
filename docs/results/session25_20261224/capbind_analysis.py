"""One-off analysis for docs/results.md ("One set for the speed range, the friction bar and the
slow end"): per stance of a recording, the stance foot's turn (scripts/stance_turns.py) and the
share of its loaded single-support ticks at which the stance-hip yaw torque (recorded out.ctrl)
sits at the k_yaw_slip cap, k_yaw_slip x mu x N x half span, with the estimate at 1 (a config
without mu_adapt).

    python docs/results/session25_20261224/capbind_analysis.py RUN_DIR
"""
import sys, json, os
import numpy as np
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "scripts"))
from stance_turns import stance_turns
from mjx_walk import configio, robot
from mjx_walk.config import Config
from mjx_walk.sensors import build_index
run = sys.argv[1]
cfg = configio.from_dict(Config, json.load(open(os.path.join(run, 'metrics.json')))['config'])
m = robot.build_model(cfg.robot, cfg.sim.physics())
idx = build_index(m)
ids = (m.body('left_foot').id, m.body('right_foot').id)
z = np.load(os.path.join(run, 'trajectory.npz'))
kys = cfg.controller.k_yaw_slip
hipyaw = np.asarray(idx.hip)[:, 0]
print('k_yaw_slip', kys, 'mu', idx.friction, 'half span', idx.contact_half_span, 'hip yaw ctrl', hipyaw)
for w in range(z['t'].shape[1]):
    t = z['t'][:, w]; ph = z['phase'][:, w]; st = z['stance'][:, w]; step = z['step'][:, w]
    load = z['heel_force'][:, w] + z['toe_force'][:, w]
    ctrl = z['out.ctrl'][:, w]
    rows = stance_turns(z, w, ids)
    out = []
    for (ttd, stp, turn) in rows:
        sel = (step == stp) & (ph <= 1)
        sel &= load[np.arange(len(t)), st] > 10
        if not sel.any(): continue
        k = np.where(sel)[0]
        lim = kys * idx.friction * load[k, st[k]] * idx.contact_half_span
        tau = np.abs(ctrl[k, hipyaw[st[k]]])
        bind = np.mean(tau >= 0.98 * lim)
        out.append((round(ttd, 1), stp, round(turn, 3), round(float(bind), 2)))
    print('walker', w, out)
