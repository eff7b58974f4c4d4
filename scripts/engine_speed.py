"""Walker-ticks/s of the engine's rollout, warm (compile excluded), several repeats.

    python scripts/engine_speed.py [--src DIR] [--config configs/default.toml] [--walkers 8] [--duration 5] [--repeats 6]

``--src`` puts another checkout's ``mjx_walk`` first on the path (e.g. ``git worktree add
/tmp/old <rev>``), to compare engines in one session on one machine.
"""

import argparse
import statistics
import sys
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--src", help="a source tree whose mjx_walk to measure (default: the installed one)")
    ap.add_argument("--config", default="configs/default.toml")
    ap.add_argument("--walkers", type=int, default=8)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=6)
    a = ap.parse_args(argv)
    if a.src:
        sys.path.insert(0, a.src)
    from mjx_walk import config, engine

    engine.enable_compilation_cache()
    cfg = config.load(a.config, [f"scenario.walkers={a.walkers}"])
    eng = engine.Engine(cfg)
    p = eng.batch_params(cfg)
    eng.run(p, a.duration)  # compile (or load), and warm up
    rates = []
    for _ in range(a.repeats):
        t = time.perf_counter()
        r = eng.run(p, a.duration)
        rates.append(a.walkers * a.duration / cfg.sim.control_dt / (time.perf_counter() - t - r.compile_s))
    print(f"{engine.__file__}: {a.walkers} walkers x {a.duration:g} s: median {statistics.median(rates):,.0f} "
          f"walker-ticks/s (runs: {', '.join(f'{x:,.0f}' for x in rates)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
