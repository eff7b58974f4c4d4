"""Random search over controller gains: every walker draws its own gains (uniform in the given
ranges), one batched rollout, one CSV row per walker (gains + metrics), best first.

A quick map of where in gain space a config walks, before a tune (``mjx-walk tune``) refines it:

    python scripts/random_search.py configs/paper.toml --walkers 4096 --duration 30 \\
        --range kp_rocker=100:1000 --range push_end_frac=0.3:0.9 --out /tmp/rs.csv

``--log NAME`` draws NAME log-uniformly. Rows are ranked by time survived, then RMS speed error.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import os
import sys
import time

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("--walkers", type=int, default=64)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--range", action="append", default=[], metavar="GAIN=LO:HI")
    ap.add_argument("--log", action="append", default=[], metavar="GAIN", help="draw this gain log-uniformly")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True, help="CSV file")
    a = ap.parse_args(argv)

    from mjx_walk import cli, config, engine

    cli.xla_gpu_defaults()
    cfg = config.load(a.config, a.set + [f"scenario.walkers={a.walkers}", f"scenario.duration={a.duration}"])
    names = [f.name for f in dataclasses.fields(cfg.controller)]
    ranges = {}
    for r in a.range:
        name, _, span = r.partition("=")
        if name not in names:
            ap.error(f"--range {r!r}: unknown gain {name!r}")
        lo, hi = (float(x) for x in span.split(":"))
        ranges[name] = (lo, hi)
    rng = np.random.default_rng(a.seed)
    draws = {}
    for name, (lo, hi) in ranges.items():
        if name in a.log:
            draws[name] = np.exp(rng.uniform(math.log(lo), math.log(hi), a.walkers))
        else:
            draws[name] = rng.uniform(lo, hi, a.walkers)
    engine.enable_compilation_cache()
    import jax.numpy as jnp

    eng = engine.Engine(cfg)
    params = eng.batch_params(cfg)
    ctrl = dataclasses.replace(params.ctrl, **{k: jnp.asarray(v, jnp.float32) for k, v in draws.items()})
    params = params.replace(ctrl=ctrl)
    t0 = time.perf_counter()
    res = eng.run(params, a.duration)
    print(f"{a.walkers} walkers x {a.duration:g} s in {time.perf_counter() - t0:.1f} s "
          f"(compile {res.compile_s:.1f} s)", file=sys.stderr)
    rows = []
    for i, r in enumerate(res.rows):
        row = {k: float(v[i]) for k, v in draws.items()}
        row.update(r)
        rows.append(row)
    rows.sort(key=lambda r: (-r["time"] if r["fell"] else -1e9, _nz(r["speed_err_rms"])))
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out + ".tmp", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    os.replace(a.out + ".tmp", a.out)
    up = sum(not r["fell"] for r in rows)
    print(f"{up}/{len(rows)} walkers standing after {a.duration:g} s; rows: {a.out}")
    for r in rows[:10]:
        print("  " + "  ".join(f"{k}={r[k]:.3g}" for k in draws) + f"  fell={r['fell']} t={r['time']:.1f} "
              f"rms={r['speed_err_rms']:.3f}")
    return 0


def _nz(x):
    return 1e9 if x != x else x


if __name__ == "__main__":
    sys.exit(main())
