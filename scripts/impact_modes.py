"""Two recorded runs of the same seeds at two physics steps, side by side: the per-step speed
error in the steady window, and the leading/trailing foot forces through two landings (one of
each impact mode). Written for the 0.5 ms convergence offset (docs/results.md).

    mjx-walk run configs/paper.toml --walkers 2 --duration 60 --record 2 --set output.record_hz=1000 \\
        --set scenario.init_noise=0.01 --set sim.timestep=T --out RUN_T        # T = 0.001, 0.0005
    python scripts/impact_modes.py RUN_0.001 RUN_0.0005 --steps 124 126 --out docs/results/impact_modes.png
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np


def step_errors(z, w, t0):
    t, st = z["t"][:, w], z["step"][:, w]
    idx = np.nonzero(np.diff(st) != 0)[0] + 1
    idx = idx[t[idx] >= t0]
    return t[idx], (z["v_step"][idx, w] - z["v_target"][idx, w]) / z["v_target"][idx, w]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs=2)
    ap.add_argument("--walker", type=int, default=0)
    ap.add_argument("--from", dest="t0", type=float, default=40.0)
    ap.add_argument("--steps", nargs=2, type=int, required=True, help="two step numbers of the second run")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    zs = [np.load(os.path.join(r, "trajectory.npz")) for r in a.runs]
    steps_ms = [json.load(open(os.path.join(r, "metrics.json")))["config"]["sim"]["timestep"] * 1e3 for r in a.runs]
    labels = [f"physics step {ms:g} ms" for ms in steps_ms]
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
    for z, lab in zip(zs, labels):
        t, e = step_errors(z, a.walker, a.t0)
        ax[0].plot(t, 100 * e, ".-", label=lab)
    ax[0].set(xlabel="time, s", ylabel="per-step speed error, %", title=f"walker {a.walker}, steady window")
    ax[0].legend(fontsize=7)
    z = zs[1]
    w = a.walker
    for k, s in enumerate(a.steps):
        i0 = int(np.nonzero(z["step"][:, w] == s)[0][0])
        lead = int(z["stance"][i0, w])
        sl = slice(i0 - 2, i0 + 45)
        tt = (z["t"][sl, w] - z["t"][i0, w]) * 1e3
        axk = ax[1 + k]
        axk.plot(tt, z["heel_force"][sl, w, lead] + z["toe_force"][sl, w, lead], label="leading foot")
        axk.plot(tt, z["heel_force"][sl, w, 1 - lead] + z["toe_force"][sl, w, 1 - lead], label="trailing foot")
        axk.plot(tt, z["out.f_des"][sl, w], "--", label="push f(i) commanded")
        ph = z["phase"][sl, w]
        lip_end = tt[np.nonzero(ph == 3)[0][0]] if (ph == 3).any() else np.nan
        axk.axvline(lip_end, color="k", lw=0.8)
        axk.set(xlabel="ms after touchdown", ylabel="normal force, N",
                title=f"{labels[1]}: step {s}, LIP ends at {lip_end:.0f} ms")
        axk.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(a.out, dpi=90)
    print("wrote", a.out)


if __name__ == "__main__":
    main()
