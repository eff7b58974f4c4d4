"""Lateral balance over time, from a recorded run (``mjx-walk run ... --record N --set
output.record_hz=200 --out DIR``): per line, the stance side and phase, the swing phase, the torso
mass centre's lateral position and speed, its lateral capture point x + vx sqrt(z / g) (the LIP's,
z the torso mass centre's height), the capture point's distance past the stance foot toward the
swing side, and both feet's X.

    python scripts/lateral_trace.py RUN_DIR [--walker 0] [--from 9.8] [--to 11.5] [--every 0.05]

Used for the sideways pushes (docs/results.md, "A swing that reaches for the floor, and a hurried swing"): a catching step that lands
inside the capture point shows as "past" still > 0 after the touchdown.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

G = 9.81
PHASES = ("ssp_heel", "ssp_toe", "lip", "dsp", "stand")


def capture_point(x, vx, z):
    """Lateral capture point of a linear inverted pendulum at height ``z`` (m): x + vx sqrt(z/g)."""
    return x + vx * np.sqrt(np.maximum(z, 1e-6) / G)


def lateral_rows(z, walker, t0, t1, every, foot_ids):
    """The table's rows (dicts) from a trajectory.npz mapping; the feet are bodies ``foot_ids``
    (left, right) of the recorded body positions."""
    t = z["t"][:, walker]
    com = z["torso_com"][:, walker]
    vx = np.gradient(com[:, 0], t)
    feet = z["xpos"][:, walker][:, list(foot_ids)]  # (n, 2, 3)
    rows, last = [], -1e9
    for i in range(len(t)):
        if not (t0 - 1e-6 <= t[i] <= t1 + 1e-6) or t[i] < last + every - 1e-6:
            continue
        last = t[i]
        st = int(z["stance"][i, walker])
        cp = capture_point(com[i, 0], vx[i], com[i, 2])
        side = 1.0 if st == 0 else -1.0  # the swing leg's X side (left stance: the right leg, +X)
        rows.append(dict(t=float(t[i]), stance="LR"[st], phase=PHASES[int(z["phase"][i, walker])],
                         swing_s=float(z["out.swing_s"][i, walker]), com_x=float(com[i, 0]),
                         vx=float(vx[i]), cp_x=float(cp), past=float(side * (cp - feet[i, st, 0])),
                         left_x=float(feet[i, 0, 0]), right_x=float(feet[i, 1, 0])))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir")
    ap.add_argument("--walker", type=int, default=0)
    ap.add_argument("--from", dest="t0", type=float, default=0.0)
    ap.add_argument("--to", dest="t1", type=float, default=1e9)
    ap.add_argument("--every", type=float, default=0.05, help="s between lines")
    a = ap.parse_args()
    import sys
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from yaw_trace import foot_body_ids  # the feet's body ids in the run's own model
    feet = foot_body_ids(a.run_dir)
    z = np.load(os.path.join(a.run_dir, "trajectory.npz"))
    print(f"{'t':>7} st {'phase':>8} {'s':>5} {'com_x':>7} {'vx':>6} {'cp_x':>7} {'past':>7} {'left_x':>7} {'right_x':>7}")
    for r in lateral_rows(z, a.walker, a.t0, a.t1, a.every, feet):
        print(f"{r['t']:7.3f} {r['stance']:>2} {r['phase']:>8} {r['swing_s']:5.2f} {r['com_x']:+7.3f} {r['vx']:+6.2f} "
              f"{r['cp_x']:+7.3f} {r['past']:+7.3f} {r['left_x']:+7.3f} {r['right_x']:+7.3f}")


if __name__ == "__main__":
    main()
