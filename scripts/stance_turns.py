"""How far each stance foot turns on the floor while it carries the walker, as the ``mu_adapt``
friction estimate sees it: per stance, the largest heading change of the stance foot since its
touchdown while it is loaded (> 10 N) in single support, from a recording
(``mjx-walk run ... --record N --set output.record_hz=100 --out DIR``).

    python scripts/stance_turns.py DIR [--threshold 0.2] [--from 0]

Prints per walker the median / 90th percentile / largest turn (rad) and the stances past the
threshold (time s, step, turn rad), then the same over all walkers.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from yaw_trace import foot_body_ids, quat_yaw  # noqa: E402  (scripts/yaw_trace.py, this folder)


def stance_turns(z, w, ids, f_on=10.0):
    """[(touchdown time s, step, largest turn rad)] for walker ``w`` of recording ``z``."""
    t, ph, st, step = z["t"][:, w], z["phase"][:, w], z["stance"][:, w], z["step"][:, w]
    yaw = np.stack([quat_yaw(z["xquat"][:, w, i]) for i in ids], 1)
    load = z["heel_force"][:, w] + z["toe_force"][:, w]
    out, cur, ref, t_td, mx = [], None, 0.0, 0.0, 0.0
    for k in range(len(t)):
        if cur is None or step[k] != cur:
            if cur is not None:
                out.append((float(t_td), int(cur), mx))
            cur, ref, t_td, mx = step[k], yaw[k, st[k]], t[k], 0.0
        if ph[k] <= 1 and load[k, st[k]] > f_on and step[k] > 0:  # SSP heel or toe, loaded
            mx = max(mx, float(abs((yaw[k, st[k]] - ref + np.pi) % (2 * np.pi) - np.pi)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir")
    ap.add_argument("--threshold", type=float, default=0.2, help="rad (mu_adapt's yaw_slip_turn)")
    ap.add_argument("--from", dest="t0", type=float, default=0.0, help="stances from this time, s")
    a = ap.parse_args()
    z = np.load(os.path.join(a.run_dir, "trajectory.npz"))
    ids = foot_body_ids(a.run_dir)
    every = []
    for w in range(z["t"].shape[1]):
        rows = [r for r in stance_turns(z, w, ids) if r[0] >= a.t0]
        tt = np.array([r[2] for r in rows])
        big = [(round(r[0], 2), r[1], round(r[2], 3)) for r in rows if r[2] > a.threshold]
        every += list(tt)
        print(f"walker {w}: {len(tt)} stances, turn median {np.median(tt):.3f} p90 {np.percentile(tt, 90):.3f} "
              f"max {tt.max():.3f} rad; past {a.threshold} (t, step, rad): {big}")
    e = np.array(every)
    print(f"all: {len(e)} stances, median {np.median(e):.3f}, p99 {np.percentile(e, 99):.3f}, max {e.max():.3f} rad, "
          f"{int((e > a.threshold).sum())} past {a.threshold}")


if __name__ == "__main__":
    main()
