import logging, sys; logging.disable(logging.WARNING)
import numpy as np
from mjx_walk import config, engine
from mjx_walk.control.state import PHASE_NAMES
args = sys.argv[1:]
t0, t1, every = float(args[0]), float(args[1]), int(args[2])
cfg = config.load(None, args[3:])
eng = engine.Engine(cfg)
r = eng.run(eng.batch_params(cfg, 1), t1, record=1, record_hz=1000)
fr = r.frames; ix = eng.idx
def roll_pitch(q):  # wxyz -> roll about -y (beta), pitch about x
    w,x,y,z=q; R=np.array([[1-2*(y*y+z*z),2*(x*y-w*z),2*(x*z+w*y)],[2*(x*y+w*z),1-2*(x*x+z*z),2*(y*z-w*x)],[2*(x*z-w*y),2*(y*z+w*x),1-2*(x*x+y*y)]])
    return np.degrees(np.arcsin(np.clip(R[2,0],-1,1))), np.degrees(np.arctan2(R[2,1],R[2,2])), np.degrees(np.arctan2(R[1,0],R[0,0]))
for k in range(len(fr.t)):
    if fr.t[k,0] < t0 or k % every: continue
    xp = fr.xpos[k,0]; com = fr.torso_com[k,0]
    rt = roll_pitch(fr.xquat[k,0,ix.torso]); rp = roll_pitch(fr.xquat[k,0,ix.pelvis])
    F = np.concatenate([fr.heel_force[k,0], fr.toe_force[k,0]])
    print(f"t={fr.t[k,0]:.3f} {PHASE_NAMES[fr.phase[k,0]]:8s} st={fr.stance[k,0]} vy={fr.v_torso[k,0]:+.2f} comx={com[0]:+.3f} "
          f"footx=[{xp[ix.foot[0],0]:+.3f} {xp[ix.foot[1],0]:+.3f}] footy=[{xp[ix.foot[0],1]:+.2f} {xp[ix.foot[1],1]:+.2f}] "
          f"torso(r,p,y)=({rt[0]:+.0f},{rt[1]:+.0f},{rt[2]:+.0f}) pel=({rp[0]:+.0f},{rp[1]:+.0f},{rp[2]:+.0f}) F={np.round(F).astype(int)} sw={fr.out.swing_s[k,0]:.2f}")
print(r.rows[0])
