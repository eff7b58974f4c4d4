"""Survival against push impulse, one panel per push direction, one line per push sweep (a
`sweeps/push_phase.toml`-style sweep: axes scenario.push.magnitude and scenario.push.angle, any
others pooled), so two gain sets' survival curves read side by side.

    python scripts/push_curves.py OUT.png LABEL=DIR [LABEL=DIR ...] [--title T]

Impulse = magnitude (N) x the spec's scenario.push.duration (s). Every walker is counted: "up" is
the share that neither fell nor diverged. Prints one table row per direction and sweep.
"""

from __future__ import annotations

import argparse

import numpy as np

from mjx_walk import plots
from mjx_walk.report import ReportError, groups, labelled_dirs, sweep_rows

DIRECTIONS = {0.0: "forward", 90.0: "right", 180.0: "backward", 270.0: "left"}
AXES = ("scenario.push.magnitude", "scenario.push.angle")


def push_curves(d: str):
    """{angle deg: (impulses N s, share up, walkers per impulse)} of one push sweep dir."""
    man, cols = sweep_rows(d)
    missing = [a for a in AXES if a not in man["axes"]]
    if missing:
        raise SystemExit(f"{d}: no {', '.join(missing)} axis; this plot takes push sweeps")
    duration = float(man["spec"]["settings"].get("scenario.push.duration", 0.1))
    out: dict[float, tuple] = {}
    for (mag, ang), idx in groups(cols, list(AXES)):
        up = [not cols["fell"][i] and not cols["diverged"][i] for i in idx]
        out.setdefault(float(ang) % 360.0, []).append((float(mag) * duration, float(np.mean(up)), len(idx)))
    return {a: tuple(np.array(v) for v in zip(*sorted(rows))) for a, rows in sorted(out.items())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("runs", nargs="+", metavar="LABEL=DIR")
    ap.add_argument("--title", default="")
    a = ap.parse_args()
    curves = [(label, push_curves(d)) for label, d in labelled_dirs(a.runs)]
    angles = sorted({ang for _, c in curves for ang in c})
    fig = plots.new_figure(3.0 * len(angles), 3.0)
    axs = np.atleast_1d(fig.subplots(1, len(angles), sharey=True))
    for ax, ang in zip(axs, angles):
        for label, c in curves:
            if ang in c:
                imp, up, n = c[ang]
                ax.plot(imp, 100 * up, "o-", ms=3, label=f"{label} ({int(n[0])} a point)")
                print(f"{DIRECTIONS.get(ang, f'{ang:g} deg'):9s} {label:12s} "
                      + " ".join(f"{i:g}:{100 * u:.0f}" for i, u in zip(imp, up)))
        ax.set_title(DIRECTIONS.get(ang, f"{ang:g} deg"), fontsize=9)
        ax.set_xlabel("impulse, N s"); ax.grid(alpha=0.3)
        ax.axhline(90.0, color="grey", ls=":", lw=1)
    axs[0].set_ylabel("walkers up, %"); axs[0].set_ylim(-5, 105)
    axs[0].legend(fontsize=7)
    fig.suptitle(a.title or "survival against push impulse", fontsize=10)
    fig.tight_layout()
    fig.savefig(a.out)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    try:
        main()
    except ReportError as e:  # not a sweep directory, or no LABEL=DIR
        raise SystemExit(f"{e}") from None
