"""Read a recorded trajectory (``mjx-walk run ... --record 1 --set output.record_hz=1000``) and
print what the gait does tick by tick: phase shares, single-support heel/toe/flat shares, push
windows (duration, TAR at start and end, end cause), step length against the law, speed band.

    python scripts/gait_trace.py RUN_DIR [--walker 0] [--from 10] [--steps 8]
    python scripts/gait_trace.py RUN_DIR --pairs      # which leg pairs overlap, when in the gait

``--pairs`` rebuilds the run's MjModel from its metrics.json (the resolved config) and measures
every leg-leg contact pair at the recorded poses with MuJoCo's own ``mj_geomDistance``, so the
engine's ``leg_gap`` is checked against MuJoCo, pair by pair.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

PHASES = ("ssp_heel", "ssp_toe", "lip", "dsp")
CAUSES = ("-", "tar", "liftoff", "timer")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir")
    ap.add_argument("--walker", type=int, default=0)
    ap.add_argument("--from", dest="t0", type=float, default=0.0, help="ignore ticks before this time, s")
    ap.add_argument("--steps", type=int, default=6, help="per-step lines to print")
    ap.add_argument("--f-on", type=float, default=10.0, help="a contact point is loaded above this, N")
    ap.add_argument("--dump", nargs=3, type=float, metavar=("T0", "T1", "EVERY"),
                    help="print one line every EVERY s between T0 and T1 instead of the summary")
    ap.add_argument("--pairs", action="store_true",
                    help="which leg-leg pairs overlap (MuJoCo's mj_geomDistance at the recorded poses)")
    a = ap.parse_args()
    if a.dump:
        return dump(np.load(os.path.join(a.run_dir, "trajectory.npz")), a.walker, *a.dump)
    if a.pairs:
        return pairs_report(a.run_dir, a.walker, a.t0)
    z = np.load(os.path.join(a.run_dir, "trajectory.npz"))
    w = a.walker
    t = z["t"][:, w]
    keep = t >= a.t0
    g = lambda k: z[k][keep, w] if z[k].ndim > 1 else z[k][keep]
    t, phase, stance = t[keep], g("phase"), g("stance")
    heel, toe = g("heel_force"), g("toe_force")
    f_des, tar = g("out.f_des"), g("out.tar")
    v = g("v_torso")
    dt = float(np.median(np.diff(t)))
    print(f"{len(t)} frames, dt {dt * 1e3:.2f} ms, t {t[0]:.2f}..{t[-1]:.2f} s")
    for i, n in enumerate(PHASES):
        print(f"  phase {n:9s} {np.mean(phase == i) * 100:5.1f} %")
    ssp = phase <= 1
    lead = stance
    h = heel[np.arange(len(t)), lead] > a.f_on
    o = toe[np.arange(len(t)), lead] > a.f_on
    ns = max(ssp.sum(), 1)
    print(f"  single support: heel only {np.sum(ssp & h & ~o) / ns * 100:5.1f} %, toe only "
          f"{np.sum(ssp & ~h & o) / ns * 100:5.1f} %, flat {np.sum(ssp & h & o) / ns * 100:5.1f} %, "
          f"unloaded {np.sum(ssp & ~h & ~o) / ns * 100:5.1f} %")
    if "push_cause" in z.files:
        cause = g("push_cause")
    else:
        cause = None
    pushing = f_des > 0
    starts = np.flatnonzero(pushing[1:] & ~pushing[:-1]) + 1
    ends = np.flatnonzero(~pushing[1:] & pushing[:-1]) + 1
    if len(starts) and len(ends) and ends[0] < starts[0]:
        ends = ends[1:]
    n = min(len(starts), len(ends))
    durs = (t[ends[:n]] - t[starts[:n]])
    print(f"  pushes: {n}, duration {np.mean(durs) * 1e3:.0f} ms (min {np.min(durs) * 1e3:.0f}, max "
          f"{np.max(durs) * 1e3:.0f}); TAR at start {np.mean(tar[starts[:n]]):+.3f}, at end "
          f"{np.mean(tar[ends[:n] - 1]):+.3f} rad" if n else "  no push")
    if cause is not None and n:
        c = cause[ends[:n]]
        print("  push end causes: " + ", ".join(f"{CAUSES[k]} {np.sum(c == k)}" for k in range(1, 4)))
    # heel -> toe transitions per single support
    trans = np.sum(ssp[1:] & ssp[:-1] & (phase[1:] == 1) & (phase[:-1] == 0) & (stance[1:] == stance[:-1]))
    nssp = np.sum(ssp[1:] & ~ssp[:-1])
    print(f"  ssp_heel -> ssp_toe transitions: {trans} in {nssp} single supports")
    print(f"  torso speed band {v.min():.3f}..{v.max():.3f} m/s; 1 s moving average "
          f"{_movavg(v, dt).min():.3f}..{_movavg(v, dt).max():.3f}")
    step = g("step")
    sl = g("step_length")
    new = np.flatnonzero(np.diff(step) > 0) + 1
    print(f"  steps {len(new)}; measured length {np.mean(sl[new]):.3f} m")
    for k in new[-a.steps:]:
        print(f"    t {t[k]:7.3f}  step {step[k]:4d}  stance {'LR'[stance[k]]}  length {sl[k]:.3f}  "
              f"v_step {g('v_step')[k]:.3f}  f {g('f_step')[k]:6.1f}")


def dump(z, w, t0, t1, every):
    t = z["t"][:, w]
    last = -1e9
    print("     t  ph  st   heelL  toeL   heelR  toeR    TAR    f_des  f_act   v_y   com_z  torso_pitch  cause  swing_s  com_x   tor_roll")
    for i in np.flatnonzero((t >= t0) & (t <= t1)):
        if t[i] - last < every - 1e-9:
            continue
        last = t[i]
        h, o = z["heel_force"][i, w], z["toe_force"][i, w]
        q = z["xquat"][i, w, 2]  # torso body (pelvis 1, torso 2)
        pitch = np.arctan2(2 * (q[0] * q[1] + q[2] * q[3]), 1 - 2 * (q[1] ** 2 + q[2] ** 2))
        print(f"{t[i]:6.3f}  {PHASES[int(z['phase'][i, w])][:4] if int(z['phase'][i, w]) < 4 else 'stnd'}  "
              f"{'LR'[int(z['stance'][i, w])]}  {h[0]:6.0f} {o[0]:6.0f}  {h[1]:6.0f} {o[1]:6.0f}  "
              f"{z['out.tar'][i, w]:+.3f}  {z['out.f_des'][i, w]:6.1f} {z['out.f_push_actual'][i, w]:6.1f}  "
              f"{z['v_torso'][i, w]:+.3f}  {z['torso_com'][i, w, 2]:.3f}  {pitch:+.3f}  "
              f"{int(z['push_cause'][i, w]) if 'push_cause' in z.files else -1}   {z['out.swing_s'][i, w]:.2f}  "
              f"{z['torso_com'][i, w, 0]:+.3f}  {np.arcsin(np.clip(2 * (q[0] * q[2] - q[3] * q[1]), -1, 1)):+.3f}")


def leg_pair_distances(m, d, qpos, dmax=0.2):
    """Signed distance of each of the model's contact pairs (the leg-leg pairs) at ``qpos``, m
    (< 0: overlap), from MuJoCo's ``mj_geomDistance`` after ``mj_kinematics``; ``dmax`` caps it."""
    import mujoco

    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    return np.array([mujoco.mj_geomDistance(m, d, m.pair_geom1[i], m.pair_geom2[i], dmax, None)
                     for i in range(m.npair)])


def pairs_report(run_dir, w, t0):
    """Per leg pair: ticks overlapping (after ``t0``), the phases and swing phase s they fall in."""
    import json

    import mujoco

    from mjx_walk import config, configio, robot

    with open(os.path.join(run_dir, "metrics.json")) as f:
        meta = json.load(f)
    cfg = configio.from_dict(config.Config, meta["config"])  # as run (as `mjx-walk ledger` reads it)
    m = robot.build_model(cfg.robot, cfg.sim.physics())
    if m.npair == 0:
        print("the model has no leg-leg pairs (sim.self_collision = false)")
        return
    d = mujoco.MjData(m)
    z = np.load(os.path.join(run_dir, "trajectory.npz"))
    t = z["t"][:, w]
    idx = np.flatnonzero(t >= t0)
    dist = np.array([leg_pair_distances(m, d, z["qpos"][i, w]) for i in idx])
    name = lambda g: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
    print(f"{len(idx)} frames from t = {t0:.2f} s; engine leg_gap min {np.min(z['leg_gap'][idx, w]) * 1e3:+.1f} mm, "
          f"MuJoCo min over the pairs {dist.min() * 1e3:+.1f} mm")
    for k in range(m.npair):
        neg = dist[:, k] < 0
        line = f"  {name(m.pair_geom1[k])} - {name(m.pair_geom2[k])}: min {dist[:, k].min() * 1e3:+6.1f} mm, {neg.sum()} frames overlap"
        if neg.any():
            ph = z["phase"][idx[neg], w].astype(int)
            shares = ", ".join(f"{PHASES[j] if j < len(PHASES) else 'stand'} {np.mean(ph == j) * 100:.0f} %"
                               for j in np.unique(ph))
            s = z["out.swing_s"][idx[neg], w]
            line += f" ({shares}; swing s {s.min():.2f}-{s.max():.2f})"
        print(line)


def _movavg(v, dt, window=1.0):
    n = max(1, int(round(window / dt)))
    if len(v) < n:
        return v
    c = np.cumsum(np.insert(v, 0, 0.0))
    return (c[n:] - c[:-n]) / n


if __name__ == "__main__":
    main()
