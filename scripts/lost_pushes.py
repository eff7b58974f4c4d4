"""Per-step pushes of a recorded run: the impulse each push delivered (the trailing foot's measured
ground force along the push, integrated over the frames with a commanded push), and the next step's
speed error; lists the pushes that delivered (almost) nothing and each walker's worst step.

    mjx-walk run CONFIG --walkers 32 --record 32 --set output.record_hz=250 ... --out RUN_DIR
    python scripts/lost_pushes.py RUN_DIR --target 1.1 [--from 20] [--lost 0.5]

Record at >= 250 Hz: a push lasts 20-35 ms, so 60 Hz frames miss most of it. `mjx-walk ledger`
has the same per-step impulse with the energy balance, for one walker recorded at every tick;
this reads every recorded walker at a coarser rate, from the rollout's own push force.
"""

from __future__ import annotations

import argparse
import os

import numpy as np


def step_pushes(z, t0: float):
    """Rows (walker, t_touchdown s, impulse N s, next step's v_step m/s) for every step after t0."""
    t = z["t"][:, 0] if z["t"].ndim > 1 else z["t"]
    dt = np.diff(t, prepend=t[0] - (t[1] - t[0]))
    step, vs, fa, fd = z["step"], z["v_step"], z["out.f_push_actual"], z["out.f_des"]
    rows = []
    for w in range(step.shape[1]):
        td = [i for i in np.nonzero(np.diff(step[:, w]))[0] + 1 if t[i] >= t0]
        for a, b in zip(td[:-1], td[1:]):
            on = fd[a:b, w] > 0.0
            rows.append((w, t[a], float(np.sum((fa[a:b, w] * dt[a:b])[on])), vs[b, w]))
    return np.array(rows, dtype=float).reshape(-1, 4)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir")
    ap.add_argument("--target", type=float, required=True, help="target speed, m/s")
    ap.add_argument("--from", dest="t0", type=float, default=20.0, help="steps from this time, s")
    ap.add_argument("--lost", type=float, default=0.5, help="a push delivering less than this is lost, N s")
    a = ap.parse_args()
    z = np.load(os.path.join(a.run_dir, "trajectory.npz"))
    r = step_pushes(z, a.t0)
    if len(r) == 0:
        raise SystemExit(f"{a.run_dir}: no steps after {a.t0} s in the recording")
    err = 100.0 * (r[:, 3] - a.target) / a.target
    lost = r[:, 2] < a.lost
    walkers = np.unique(r[:, 0]).astype(int)
    print(f"{len(r)} pushes of {len(walkers)} walkers after {a.t0:g} s; impulse median {np.median(r[:, 2]):.2f} N s")
    print(f"lost (< {a.lost:g} N s): {int(lost.sum())}; the next step's speed error, median "
          + (f"{np.median(err[lost]):+.1f} %" if lost.any() else "-"))
    for w in walkers:
        m = r[:, 0] == w
        j = np.argmin(err[m])
        mark = f"  lost pushes at {', '.join(f'{x:.2f}' for x in r[m & lost, 1])} s" if (m & lost).any() else ""
        print(f"walker {w:3d}: worst step {err[m][j]:+.1f} % (push at {r[m, 1][j]:.2f} s){mark}")


if __name__ == "__main__":
    main()
