"""Numerical convergence of the headline metrics: the same scenario and seeds at several physics
steps and solver iterations, one batch per combination; a Markdown table (and a CSV of every
walker) with the change of each metric against the finest setting.

    python scripts/convergence.py configs/paper.toml --walkers 8 --duration 60 \\
        --combo 1:2 --combo 0.5:2 --combo 0.25:2 --combo 1:4 --combo 1:10 --out docs/results/convergence

A combination is ``STEP_MS:ITERATIONS`` (the control stays at the config's rate; the substeps
follow). Batch figures count every walker (a fallen walker's error columns are NaN and it is
counted in "standing").
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("--walkers", type=int, default=8)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--combo", action="append", default=[], metavar="STEP_MS:ITERATIONS")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--out", required=True, help="output prefix: PREFIX.md and PREFIX.csv")
    a = ap.parse_args(argv)
    combos = []
    for c in a.combo or ["1:2", "0.5:2", "1:4"]:
        try:
            ms, it = c.split(":")
            combos.append((float(ms), int(it)))
        except ValueError:
            ap.error(f"--combo {c!r}: expected STEP_MS:ITERATIONS, e.g. 0.5:2")

    from mjx_walk import atomic, config, engine, runtime

    runtime.xla_gpu_defaults()
    engine.enable_compilation_cache()
    rows, summary = [], []
    for ms, it in combos:
        cfg = config.load(a.config, a.set + [f"scenario.walkers={a.walkers}", f"scenario.duration={a.duration}",
                                             f"sim.timestep={ms / 1e3}", f"sim.iterations={it}"])
        eng = engine.Engine(cfg)
        t0 = time.perf_counter()
        res = eng.run(eng.batch_params(cfg), a.duration)
        wall = time.perf_counter() - t0
        for r in res.rows:
            rows.append({"step_ms": ms, "iterations": it, **r})
        up = [r for r in res.rows if not r["fell"]]
        g = lambda k: [r[k] for r in up]
        summary.append({
            "step_ms": ms, "iterations": it, "standing": f"{len(up)}/{len(res.rows)}",
            "worst_step": max(g("speed_err_max")) if up else math.nan,
            "worst_step_median": float(np.median(g("speed_err_max"))) if up else math.nan,
            "rms_mean": float(np.mean(g("speed_err_rms"))) if up else math.nan,
            "mean_err": float(np.mean(g("speed_err_mean"))) if up else math.nan,
            "step_length": float(np.mean(g("step_length_mean"))) if up else math.nan,
            "cot": float(np.mean(g("cost_of_transport"))) if up else math.nan,
            "impulse_ratio": float(np.mean(g("push_impulse_ratio"))) if up else math.nan,
            "wall_s": wall,
        })
        print(f"{ms:g} ms, {it} iterations: {summary[-1]['standing']} standing, worst step "
              f"{summary[-1]['worst_step'] * 100:.2f} %, {wall:.0f} s", file=sys.stderr, flush=True)
    ref = min(summary, key=lambda s: (s["step_ms"], -s["iterations"]))  # the finest setting
    import jax

    lines = [f"`python scripts/convergence.py {a.config} --walkers {a.walkers} --duration {a.duration:g}"
             + "".join(f" --combo {ms:g}:{it}" for ms, it in combos) + "".join(f" --set {s}" for s in a.set)
             + f"` ({jax.devices()[0].device_kind}; per-step speed error in the steady window; "
             f"Δ = percentage points against {ref['step_ms']:g} ms / {ref['iterations']} iterations)", "",
             "| physics step | iterations | standing | worst step % (max / median over walkers) | Δ worst (median) | "
             "RMS % | mean % | step length m | CoT | push impulse share | wall s |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in summary:
        d = (s["worst_step_median"] - ref["worst_step_median"]) * 100
        lines.append(f"| {s['step_ms']:g} ms | {s['iterations']} | {s['standing']} | {s['worst_step'] * 100:.2f} / "
                     f"{s['worst_step_median'] * 100:.2f} | {d:+.2f} | {s['rms_mean'] * 100:.2f} | "
                     f"{s['mean_err'] * 100:+.2f} | {s['step_length']:.3f} | {s['cot']:.3f} | "
                     f"{s['impulse_ratio']:.2f} | {s['wall_s']:.0f} |")
    table = "\n".join(lines) + "\n"
    atomic.write_table_atomic(a.out, rows, table)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
