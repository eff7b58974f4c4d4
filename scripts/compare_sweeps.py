"""Two or more one-axis sweeps side by side: walkers up and the worst step (median of those up)
against the swept value, one line per sweep (e.g. a robustness map for the paper and the tuned gains).

    python scripts/compare_sweeps.py OUT.png LABEL=DIR [LABEL=DIR ...] [--title T]

Every walker is counted: "up" is the share that neither fell nor diverged; the worst step is the
largest per-step speed error in the steady window (speed_err_max), median over the walkers up.
"""

from __future__ import annotations

import argparse

import numpy as np

from mjx_walk import plots
from mjx_walk.report import ReportError, groups, labelled_dirs, sweep_rows


def one_axis_curve(d: str):
    """(axis name, values, share up, worst-step median %, walkers per value) of one sweep dir."""
    man, cols = sweep_rows(d)
    names = list(man["axes"])
    if len(names) != 1:
        raise SystemExit(f"{d}: {len(names)} axes; this plot takes one-axis sweeps")
    xs, up, worst, n = [], [], [], []
    for (x,), idx in groups(cols, names):
        ok = [i for i in idx if not cols["fell"][i] and not cols["diverged"][i]]
        w = np.array([np.nan if cols["speed_err_max"][i] is None else cols["speed_err_max"][i] for i in ok], float)
        xs.append(float(x)); n.append(len(idx)); up.append(len(ok) / len(idx))
        worst.append(100.0 * np.nanmedian(w) if w.size and np.isfinite(w).any() else np.nan)
    return names[0], np.array(xs), np.array(up), np.array(worst), n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("runs", nargs="+", metavar="LABEL=DIR")
    ap.add_argument("--title", default="")
    a = ap.parse_args()
    fig = plots.new_figure(8.0, 3.2)
    ax1, ax2 = fig.subplots(1, 2)
    name = None
    for label, d in labelled_dirs(a.runs):
        nm, xs, up, worst, n = one_axis_curve(d)
        if name is not None and nm != name:
            raise SystemExit(f"{d} sweeps {nm}, the others {name}")
        name = nm
        ax1.plot(xs, 100 * up, "o-", label=f"{label} ({n[0]} a value)")
        ax2.plot(xs, worst, "o-", label=label)
    ax1.set_ylabel("walkers up, %"); ax1.set_ylim(-5, 105)
    ax2.set_ylabel("worst step, median of those up, %"); ax2.axhline(5.0, color="grey", ls=":", lw=1)
    for ax in (ax1, ax2):
        ax.set_xlabel(name); ax.grid(alpha=0.3)
    ax2.set_xlim(ax1.get_xlim())
    ax1.legend(fontsize=8)
    fig.suptitle(a.title or name, fontsize=10)
    fig.tight_layout()
    fig.savefig(a.out)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    try:
        main()
    except ReportError as e:  # not a sweep directory, or no LABEL=DIR
        raise SystemExit(f"{e}") from None
