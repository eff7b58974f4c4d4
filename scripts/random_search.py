"""Random search over controller gains: every walker draws its own gains (uniform in the given
ranges), one batched rollout, one CSV row per walker (gains + metrics), best first.

A quick map of where in gain space a config walks, before a tune (``mjx-walk tune``) refines it:

    python scripts/random_search.py configs/paper.toml --walkers 4096 --duration 30 \\
        --range kp_rocker=100:1000 --range push_end_frac=0.3:0.9 --out /tmp/rs.csv

``--log NAME`` draws NAME log-uniformly. Rows are ranked by time survived, then RMS speed error.

With ``--speeds 0.5,0.69,0.83`` and ``--seeds 2`` each drawn gain set (a candidate) is run at
every constant target speed (kicked at that speed) with every seed, all in one batch
(walkers = candidates x speeds x seeds); a second CSV (``OUT`` with ``_candidates`` before the
suffix) ranks the candidates by walkers standing, then their worst RMS speed error (falls count).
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
    ap.add_argument("--speeds", default="", help="comma-separated constant target speeds, m/s (each candidate runs at each)")
    ap.add_argument("--seeds", type=int, default=1, help="seeds per candidate and speed")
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
    speeds = [float(v) for v in a.speeds.split(",") if v.strip()] or [None]
    per = len(speeds) * a.seeds
    if a.walkers % per:
        ap.error(f"--walkers {a.walkers} is not a multiple of speeds x seeds = {per}")
    n_cand = a.walkers // per
    rng = np.random.default_rng(a.seed)
    draws = {}
    for name, (lo, hi) in ranges.items():
        if name in a.log:
            d = np.exp(rng.uniform(math.log(lo), math.log(hi), n_cand))
        else:
            d = rng.uniform(lo, hi, n_cand)
        draws[name] = np.repeat(d, per)  # walker = candidate * per + speed * seeds + seed
    cand = np.repeat(np.arange(n_cand), per)
    speed_of = np.tile(np.repeat(np.array([np.nan if v is None else v for v in speeds]), a.seeds), n_cand)
    engine.enable_compilation_cache()
    import jax.numpy as jnp

    eng = engine.Engine(cfg)
    params = eng.batch_params(cfg)
    ctrl = dataclasses.replace(params.ctrl, **{k: jnp.asarray(v, jnp.float32) for k, v in draws.items()})
    params = params.replace(ctrl=ctrl)
    if speeds != [None]:
        sv = jnp.asarray(np.broadcast_to(speed_of[:, None], params.speed_v.shape), jnp.float32)
        params = params.replace(speed_v=sv, init_speed=jnp.asarray(speed_of, jnp.float32))
    t0 = time.perf_counter()
    res = eng.run(params, a.duration)
    print(f"{a.walkers} walkers x {a.duration:g} s in {time.perf_counter() - t0:.1f} s "
          f"(compile {res.compile_s:.1f} s)", file=sys.stderr)
    rows = []
    for i, r in enumerate(res.rows):
        row = {"candidate": int(cand[i]), "target_speed": float(speed_of[i])}
        row.update({k: float(v[i]) for k, v in draws.items()})
        row.update(r)
        rows.append(row)
    rows.sort(key=lambda r: (-r["time"] if r["fell"] else -1e9, _nz(r["speed_err_rms"])))
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out + ".tmp", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    os.replace(a.out + ".tmp", a.out)
    if per > 1:
        _write_candidates(a.out, rows, list(draws), n_cand)
    up = sum(not r["fell"] for r in rows)
    print(f"{up}/{len(rows)} walkers standing after {a.duration:g} s; rows: {a.out}")
    for r in rows[:10]:
        print("  " + "  ".join(f"{k}={r[k]:.3g}" for k in draws) + f"  fell={r['fell']} t={r['time']:.1f} "
              f"rms={r['speed_err_rms']:.3f}")
    return 0


def _write_candidates(out, rows, gains, n_cand):
    """One row per candidate: its gains, walkers standing, worst RMS / max speed error (falls: inf)."""
    by = {}
    for r in rows:
        by.setdefault(r["candidate"], []).append(r)
    cands = []
    for c, rs in by.items():
        row = {"candidate": c, **{g: rs[0][g] for g in gains}}
        row["standing"] = sum(not r["fell"] for r in rs)
        row["walkers"] = len(rs)
        row["min_time"] = min(r["time"] for r in rs)
        row["worst_rms"] = max(math.inf if r["fell"] else _nz(r["speed_err_rms"]) for r in rs)
        row["worst_max"] = max(math.inf if r["fell"] else _nz(r["speed_err_max"]) for r in rs)
        row["worst_mean"] = max(math.inf if r["fell"] else abs(_nz(r["speed_err_mean"])) for r in rs)
        cands.append(row)
    cands.sort(key=lambda r: (-r["standing"], -r["min_time"], r["worst_rms"]))
    root, ext = os.path.splitext(out)
    path = f"{root}_candidates{ext or '.csv'}"
    with open(path + ".tmp", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(cands[0]))
        w.writeheader()
        w.writerows(cands)
    os.replace(path + ".tmp", path)
    print(f"{sum(r['standing'] == r['walkers'] for r in cands)}/{n_cand} candidates with every walker "
          f"standing; candidates: {path}")
    for r in cands[:15]:
        print("  " + "  ".join(f"{g}={r[g]:.3g}" for g in gains) + f"  up={r['standing']}/{r['walkers']} "
              f"rms={r['worst_rms']:.3f} max={r['worst_max']:.3f} mean={r['worst_mean']:.3f}")


def _nz(x):
    return 1e9 if x != x else x


if __name__ == "__main__":
    sys.exit(main())
