"""Heading of the pelvis and both feet over time, from recorded runs (``mjx-walk run ... --record 1
--set output.record_hz=1000 --out DIR``): a figure, one panel a run, and the ranges printed.

    python scripts/yaw_trace.py OUT.png "paper 0.83 m/s=runs/p83" "bar 0.8 m/s=runs/b08" [--from 13 --to 15]

A gait whose stance foot spins under the stance-hip yaw torque shows here as feet turned by
0.5-1 rad while loaded and a pelvis swinging by tenths of a radian a step (docs/results.md, "The
twisting gait"); the speed metrics do not see it. Yaw is the heading from the walking direction
(+Y; the body's x axis against world x), rad.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

FOOT_BODIES = ("left_foot", "right_foot")


def quat_yaw(q):
    """Heading (rotation about world z) of unit quaternions ``q`` (..., 4) in MuJoCo's w, x, y, z order, rad."""
    w, x, y, z = (q[..., i] for i in range(4))
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def foot_body_ids(run_dir: str) -> tuple[int, int]:
    """Body indices of the two feet in the run's model (rebuilt from its metrics.json)."""
    import json

    from mjx_walk import configio, robot
    from mjx_walk.config import Config

    with open(os.path.join(run_dir, "metrics.json")) as f:
        cfg = configio.from_dict(Config, json.load(f)["config"])  # as run
    m = robot.build_model(cfg.robot, cfg.sim.physics())
    return tuple(m.body(n).id for n in FOOT_BODIES)


def yaw_series(run_dir: str, walker: int = 0, feet=None):
    """(t, pelvis yaw, left foot yaw, right foot yaw, left foot load N, right foot load N) of a recording."""
    z = np.load(os.path.join(run_dir, "trajectory.npz"))
    feet = feet if feet is not None else foot_body_ids(run_dir)
    load = z["heel_force"][:, walker] + z["toe_force"][:, walker]
    return (z["t"][:, 0], quat_yaw(z["qpos"][:, walker, 3:7]), quat_yaw(z["xquat"][:, walker, feet[0]]),
            quat_yaw(z["xquat"][:, walker, feet[1]]), load[:, 0], load[:, 1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_png")
    ap.add_argument("runs", nargs="+", metavar="LABEL=RUN_DIR")
    ap.add_argument("--from", dest="t0", type=float, default=None, help="start of the plotted window, s (default: 2 s before the end)")
    ap.add_argument("--to", dest="t1", type=float, default=None, help="end of the plotted window, s (default: the end)")
    ap.add_argument("--walker", type=int, default=0)
    a = ap.parse_args()
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(a.runs), 1, figsize=(9, 2.5 * len(a.runs)), sharex=True, squeeze=False)
    for ax, spec in zip(axes[:, 0], a.runs):
        if "=" not in spec:
            raise SystemExit(f"yaw_trace: {spec!r} is not LABEL=RUN_DIR")
        label, run = spec.split("=", 1)
        t, pel, lf, rf, l_load, _ = yaw_series(run, a.walker)
        t1 = a.t1 if a.t1 is not None else t[-1]
        t0 = a.t0 if a.t0 is not None else t1 - 2.0
        s = (t >= t0) & (t <= t1)
        if not s.any():
            raise SystemExit(f"yaw_trace: {run} has no frames between {t0} and {t1} s")
        print(f"{label}: pelvis yaw {pel[s].min():+.3f} .. {pel[s].max():+.3f}, left foot {lf[s].min():+.3f} .. "
              f"{lf[s].max():+.3f}, right foot {rf[s].min():+.3f} .. {rf[s].max():+.3f} rad ({t0:g}-{t1:g} s)")
        ax.plot(t[s], pel[s], "k", lw=2, label="pelvis")
        ax.plot(t[s], lf[s], "b", lw=1, label="left foot")
        ax.plot(t[s], rf[s], "r", lw=1, label="right foot")
        ax.fill_between(t[s], -1.3, 1.3, where=l_load[s] > 50.0, color="b", alpha=0.06, lw=0)
        ax.set_ylim(-1.3, 1.3)
        ax.set_ylabel("yaw, rad")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8, ncol=3)
    axes[-1, 0].set_xlabel("t, s (shaded: left foot loaded > 50 N)")
    fig.suptitle("Heading of the pelvis and the feet (0: the walking direction +Y)", fontsize=10)
    fig.tight_layout()
    fig.savefig(a.out_png, dpi=110)
    print(f"wrote {a.out_png}")


if __name__ == "__main__":
    main()
