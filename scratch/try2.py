import logging, sys, time; logging.disable(logging.WARNING)
import numpy as np, jax
from mjx_walk import config, engine
from mjx_walk.control.state import PHASE_NAMES
from mjx_walk.robot import joint_names
args = sys.argv[1:]
t0, t1, every = float(args[0]), float(args[1]), int(args[2])
cfg = config.load(None, args[3:])
eng = engine.Engine(cfg)
p = eng.batch_params(cfg, 1)
r = eng.run(p, t1, record=1, record_hz=1000)
fr = r.frames
np.set_printoptions(precision=0, suppress=True, linewidth=250)
for k in range(len(fr.t)):
    if fr.t[k,0] < t0 or k % every: continue
    print(f"t={fr.t[k,0]:.3f} {PHASE_NAMES[fr.phase[k,0]]:8s} st={fr.stance[k,0]} tar={fr.out.tar[k,0]:+.2f} v={fr.v_torso[k,0]:+.2f} z={fr.torso_com[k,0,2]:.2f} F={np.concatenate([fr.heel_force[k,0],fr.toe_force[k,0]])} fd={fr.out.f_des[k,0]:.0f} fa={fr.out.f_push_actual[k,0]:.0f} dirErr={np.degrees(fr.out.push_dir_err[k,0]):.0f} te={fr.out.torso_err[k,0]:.2f} pe={fr.out.pelvis_err[k,0]:.2f} tau={fr.out.ctrl[k,0][:15]}")
print(r.rows[0])
