"""Batch scan: python3 scan.py DURATION "BASE OVERRIDES" "VARIANT1 OVERRIDES" "VARIANT2" ...
Model built from BASE (+ first variant's sim/robot keys must equal base); controller/scenario keys may vary."""
import logging, sys, time; logging.disable(logging.WARNING)
import numpy as np, jax
from mjx_walk import config, engine
args = sys.argv[1:]
dur = float(args[0]); base = args[1].split()
variants = [v.split() for v in args[2:]] or [[]]
cfg0 = config.load(None, base)
eng = engine.Engine(cfg0)
ps = [eng.params_from_config(config.load(None, base + v), 0) for v in variants]
t0 = time.time()
r = eng.run(engine.Engine.stack(ps), dur, record=len(ps), record_hz=100)
print(f"wall {time.time()-t0:.0f}s")
fr = r.frames
for i, (v, row) in enumerate(zip(variants, r.rows)):
    tf = row['t_fall'] if row['fell'] else dur
    vs = fr.v_torso[:, i]; t = fr.t[:, i]
    alive = t < tf
    vm = row['distance'] / max(tf, 1e-3)
    print(f"[{i:2d}] {' '.join(v):60s} fell={row['fell']!s:5} t={tf:5.2f} dist={row['distance']:+.2f} "
          f"v={vm:+.2f} steps={row['steps']} L={row['step_length_mean']:.3f} verr={row['speed_err_mean']:+.2f} "
          f"zmin={fr.torso_com[alive, i, 2].min() if alive.any() else 0:.2f}")
