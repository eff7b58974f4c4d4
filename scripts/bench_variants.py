"""Whole-walker rate of several engine/solver variants, in one process on one card, as ratios.

Each variant is a list of ``--set`` overrides on the same config; every variant compiles its
own rollout and is timed like ``mjx-walk bench`` (warm-up, median of ``--repeats`` calls).
Prints one table (walker M steps/s, ratio to the first variant) and writes JSON.

    python scripts/bench_variants.py --walkers 4096 --steps 200 --repeats 3 --json out.json
"""

from __future__ import annotations

import argparse
import json
import sys

# fidelity of each on the CPU (paper.toml, 4 seeds, 60 s): docs/benchmarks.md
VARIANTS = {
    "base": [],
    "euler": ["sim.integrator=\"euler\""],  # same trajectory as implicitfast here
    "euler_nodamp": ["sim.integrator=\"euler\"", "sim.eulerdamp=false"],  # one factorisation fewer
    "ls2": ["sim.ls_iterations=2"],
    "unroll2": ["sim.scan_unroll=2"],
    # the tick loop's chunk shape (same trajectory, test_engine.py): 99 scanned ticks + 1, or 100
    "peel": ["sim.tick_loop=\"scan_peel\""],
    "scan": ["sim.tick_loop=\"scan\""],
    "scan_unroll2": ["sim.tick_loop=\"scan\"", "sim.scan_unroll=2"],
    "ctrl2ms": ["sim.control_dt=0.002"],  # controller at 500 Hz, 2 physics steps per tick
    "limits_legs": ["sim.joint_limits=\"legs\""],  # 53 -> 38 constraint rows
    "dt2ms": ["sim.timestep=0.002", "sim.control_dt=0.002"],  # half the steps per simulated second
    "newton1": ["sim.iterations=1"],  # the stock humanoid's setting
    # the levers that keep the walk, together
    "combo": ["sim.integrator=\"euler\"", "sim.eulerdamp=false", "sim.ls_iterations=2",
              "sim.joint_limits=\"legs\""],
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default="configs/paper.toml")
    ap.add_argument("--walkers", type=int, default=4096)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", default=",".join(VARIANTS), help="comma-separated variant names")
    ap.add_argument("--json")
    ap.add_argument("--xla-flags", default="",
                    help="appended to XLA_FLAGS before JAX starts (e.g. --xla_gpu_triton_gemm_any=true)")
    a = ap.parse_args(argv)
    if a.xla_flags:
        import os

        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + a.xla_flags).strip()

    from mjx_walk import bench, cli, config, engine

    cli.xla_gpu_defaults()  # as mjx-walk does (autotuner off unless XLA_FLAGS names a level)

    engine.enable_compilation_cache()
    names = [n for n in a.only.split(",") if n]
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        ap.error(f"unknown variant(s) {unknown}; known: {list(VARIANTS)}")
    rows = []
    for name in names:
        cfg = config.load(a.config, VARIANTS[name])
        r = bench.bench_walker(cfg, a.walkers, a.steps, a.repeats)
        row = {"variant": name, "sets": VARIANTS[name], "xla_flags": a.xla_flags, "walkers": a.walkers,
               "rate": r["rate"], "compile_s": r["compile_s"], "xla_compile_s": r["xla_compile_s"],
               "program_bytes": r["program_bytes"], "times": r["times"], "fell": r["fell"]}
        rows.append(row)
        print(json.dumps(row), file=sys.stderr, flush=True)
    base = rows[0]["rate"]
    print(f"device: {bench._device()}  versions: {bench._versions()}  walkers: {a.walkers}"
          + (f"  XLA_FLAGS+= {a.xla_flags}" if a.xla_flags else ""))
    print(f"{'variant':>10} {'M steps/s':>10} {'ratio':>6} {'jit s':>6}")
    for r in rows:
        print(f"{r['variant']:>10} {r['rate'] / 1e6:>10.4g} {r['rate'] / base:>6.2f} {r['compile_s']:>6.1f}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"device": bench._device(), "versions": bench._versions(), "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
