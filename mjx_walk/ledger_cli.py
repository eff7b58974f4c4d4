"""``mjx-walk ledger RUN_DIR``: the per-step energy ledger of a recorded run (mjx_walk.ledger)."""

from __future__ import annotations

import json
import math
import os


def register(sub) -> None:
    """Add the ``ledger`` subcommand."""
    p = sub.add_parser("ledger", help="energy ledger per step of a run recorded at every tick "
                                      "(push work, landing loss, balance)")
    p.add_argument("run_dir", help="a `mjx-walk run --record N --set output.record_hz=1000 --out DIR` directory")
    p.add_argument("--walker", type=int, default=0, help="recorded walker to balance (default 0)")
    p.add_argument("--from", dest="t0", type=float, default=0.0, help="steps that start before this are left out, s")
    p.add_argument("--to", dest="t1", type=float, default=None, help="steps that end after this are left out, s")
    p.add_argument("--csv", help="per-step rows to this CSV (default RUN_DIR/ledger_w<walker>.csv)")
    p.add_argument("--figure", help="draw push work vs landing loss and the push impulse to this PNG")
    p.add_argument("--joints", action="store_true",
                   help="also print the actuator work per step by joint, stance leg against the other leg")
    p.set_defaults(func=cmd_ledger)


def cmd_ledger(a) -> int:
    from mjx_walk.cli import UsageError

    if a.t1 is not None and a.t1 <= a.t0:
        raise UsageError(f"--to {a.t1:g} must be later than --from {a.t0:g} (s)")
    meta_path = os.path.join(a.run_dir, "metrics.json")
    traj_path = os.path.join(a.run_dir, "trajectory.npz")
    for path in (meta_path, traj_path):
        if not os.path.exists(path):
            raise UsageError(f"{path} not found: record the run with `mjx-walk run CONFIG --record 1 "
                             f"--set output.record_hz=1000 --out {a.run_dir}`")
    import numpy as np

    from mjx_walk import config, configio, ledger, robot

    with open(meta_path) as f:
        meta = json.load(f)
    try:
        cfg = configio.from_dict(config.Config, meta["config"])
    except (KeyError, configio.ConfigError) as e:
        raise UsageError(f"{meta_path}: its config cannot be read ({e})") from None
    z = np.load(traj_path)
    n_rec = z["t"].shape[1] if z["t"].ndim > 1 else 1
    if not 0 <= a.walker < n_rec:
        raise UsageError(f"--walker {a.walker}: the run recorded walkers 0..{n_rec - 1}")
    model = robot.build_model(cfg.robot, cfg.sim.physics())
    try:
        rows = ledger.step_ledger(dict(z), model, cfg, a.walker)
    except ledger.LedgerError as e:
        raise UsageError(f"{traj_path}: {e}") from None
    rows = [r for r in rows if r["t_start"] >= a.t0 and (a.t1 is None or r["t_end"] <= a.t1)]
    if not rows:
        window = f" between {a.t0:g} and {a.t1:g} s" if a.t1 is not None else (f" from {a.t0:g} s" if a.t0 else "")
        print(f"no complete step in the recording{window} (a step runs from one touchdown to the next)")
        return 1
    s = ledger.summary(rows)
    print(f"walker {a.walker}: {s['steps']} steps from {rows[0]['t_start']:.2f} s to {rows[-1]['t_end']:.2f} s")
    print(f"  push work (trailing leg while pushing) {s['w_push']:9.1f} J   {s['w_push'] / s['steps']:6.2f} J/step")
    print(f"  landing loss (constraint work in LIP)  {s['w_impact']:9.1f} J   {s['w_impact'] / s['steps']:6.2f} J/step")
    print(f"  all actuators: net {s['w_act']:.1f} J (positive {s['w_act_pos']:.1f}, negative {s['w_act_neg']:.1f})")
    ext = f", external (push, hand) {s['w_external']:.1f} J" if s["w_external"] else ""
    print(f"  constraint (contacts, limits) {s['w_constraint']:.1f} J, passive {s['w_passive']:.1f} J{ext}")
    print(f"  change of KE + PE {s['d_energy']:.2f} J; balance residual {s['residual']:.2f} J "
          f"(per step |residual| / gross work: median {s['residual_share_median']:.2%}, "
          f"worst {s['residual_share_max']:.2%})")
    print(f"  push impulse: {s['impulse_ratio']:.1%} of the commanded f(i) x duration")
    if a.joints:
        print("  actuator work per step by joint, J (mean over these steps; stance = the leg in stance at each tick,")
        print("  other = swing, or trailing while pushing)")
        print(f"    {'joint':12s} {'stance':>8s} {'other':>8s}")
        for name, w_st, w_ot in ledger.joint_table(rows):
            other = "" if math.isnan(w_ot) else f"{w_ot:8.2f}"
            print(f"    {name:12s} {w_st:8.2f} {other:>8s}")
    out_csv = a.csv or os.path.join(a.run_dir, f"ledger_w{a.walker}.csv")
    ledger.write_csv(rows, out_csv)
    print(f"rows: {out_csv}")
    if a.figure:
        ledger.figure(rows, a.figure, title=f"{meta.get('config_path', '')} walker {a.walker}: energy ledger")
        print(f"figure: {a.figure}")
    return 0
