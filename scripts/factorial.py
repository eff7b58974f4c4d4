"""Main effects of a factorial sweep: for each axis, the walkers within the speed bar, the walkers
up and the mean RMS step error at each of its values, pooled over every other axis.

    python scripts/factorial.py DIR [--worst 0.05] [--rms 0.015] [--top 8] [--rank bar|up] [--over AXIS ...]

Every walker is counted: "up" neither fell nor diverged; "bar" is up with the worst step
(speed_err_max) <= --worst and the RMS step error (speed_err_rms) <= --rms in the steady window
(issue #13's bar, the tune's default: 5 % and 1.5 %). The mean RMS is over the walkers up. --top prints the grid
points with the most walkers within the bar (--rank up: the most walkers up), pooled over the
axes named by --over (e.g. the push instant of a push sweep).
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

from mjx_walk.report import groups
from mjx_walk.sweep.store import read_rows
from mjx_walk.tune.spec import BAR_DEFAULT

RMS, WORST = BAR_DEFAULT  # issue #13's speed bar, as the tune scores it


def _floats(cols, name):
    return np.array([np.nan if v is None else v for v in cols[name]], float)


def walker_flags(cols, worst=WORST, rms=RMS):
    """(up, bar, rms) per walker: up = neither fell nor diverged; bar = up and within both limits."""
    up = ~np.array(cols["fell"], bool) & ~np.array(cols["diverged"], bool)
    e_max, e_rms = _floats(cols, "speed_err_max"), _floats(cols, "speed_err_rms")
    with np.errstate(invalid="ignore"):
        bar = up & (e_max <= worst) & (e_rms <= rms)
    return up, bar, e_rms


def main_effects(d: str, worst=WORST, rms=RMS):
    """{axis: [(value, walkers, up, within the bar, mean RMS of those up), ...]} of one sweep dir."""
    names = json.load(open(os.path.join(d, "manifest.json")))["axes"]  # swept names (store.check_manifest)
    cols = read_rows(d).to_pydict()
    up, bar, e_rms = walker_flags(cols, worst, rms)
    out = {}
    for name in names:
        rows = []
        for (x,), idx in groups(cols, [name]):
            idx = np.asarray(idx)
            r = e_rms[idx][up[idx]]
            rows.append((x, len(idx), int(up[idx].sum()), int(bar[idx].sum()),
                         float(np.nanmean(r)) if r.size and np.isfinite(r).any() else float("nan")))
        out[name] = rows
    return out, names, cols, up, bar


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir")
    ap.add_argument("--worst", type=float, default=WORST)
    ap.add_argument("--rms", type=float, default=RMS)
    ap.add_argument("--top", type=int, default=8)
    ap.add_argument("--rank", choices=("bar", "up"), default="bar")
    ap.add_argument("--over", nargs="*", default=[], metavar="AXIS", help="axes pooled in the --top points")
    a = ap.parse_args()
    eff, names, cols, up, bar = main_effects(a.dir, a.worst, a.rms)
    print(f"{a.dir}: {len(up)} walkers, {int(up.sum())} up, {int(bar.sum())} within the bar "
          f"(worst step <= {100 * a.worst:g} %, RMS <= {100 * a.rms:g} %)")
    print("| axis | value | walkers | up | within the bar | mean RMS of those up |")
    print("|---|---|---|---|---|---|")
    for name in names:
        for x, n, u, b, r in eff[name]:
            print(f"| {name} | {x:.6g} | {n} | {u} | {b} ({100 * b / n:.0f} %) | {100 * r:.2f} % |")
    if a.top > 0:
        unknown = [o for o in a.over if o not in names]
        if unknown:
            raise SystemExit(f"--over {unknown[0]}: not an axis of {a.dir} ({', '.join(names)})")
        keep = [n for n in names if n not in a.over]
        flag = up if a.rank == "up" else bar
        pts = sorted(((int(flag[np.asarray(idx)].sum()), len(idx), key) for key, idx in groups(cols, keep)),
                     key=lambda t: -t[0])
        what = "up" if a.rank == "up" else "within the bar"
        print(f"\ngrid points with the most walkers {what} ({', '.join(keep)}):")
        for b, n, key in pts[:a.top]:
            print(f"  {b}/{n}  " + ", ".join(f"{x:.6g}" for x in key))


if __name__ == "__main__":
    main()
