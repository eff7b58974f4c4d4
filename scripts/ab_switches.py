"""A/B of the departures from the paper: each variant (controller settings over a base config)
times N seeds, all in one batched rollout; a Markdown table and a CSV of every walker.

    python scripts/ab_switches.py configs/paper.toml --seeds 16 --duration 200 --out docs/results/ab

Variants are controller settings (traced gains: one compilation for all) or, under the key
"scenario", config overrides of the walker's own parameters (the start, the hand: also traced
data, the same compilation). Batch figures count every walker: survival is "standing / all", the
error columns are over the standing walkers, and the table says how many that is.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np

# name -> controller overrides (the paper's method is the base config itself)
VARIANTS = {
    "paper (base)": {},
    "flat_foot": {"flat_foot": 1.0},
    "comp_full_waist": {"comp_full_waist": 1.0},
    "k_speed_place=0.2": {"k_speed_place": 0.2},
    "land_from_com": {"land_from_com": 1.0},
    "push on a 0.12 s clock": {"push_sweep": 1.0, "push_max_time": 0.12, "push_min_time": 10.0},
    "torso lean 0.03 rad": {"torso_pitch": 0.03},
    "push_lead_force=75 N": {"push_lead_force": 75.0},       # configs/fast.toml's value
    "k_yaw_slip=1": {"k_yaw_slip": 1.0},                    # yaw torque capped at the whole friction couple
    "k_yaw_swing=1": {"k_yaw_swing": 1.0},                  # configs/fast.toml's value
    "k_cop_cp=0.5": {"k_cop_cp": 0.5},                      # COP moved half the capture point's offset
    "step_speed_apex=1": {"step_speed_apex": 1.0},          # step length from the apex speed now (2026-12-23)
    "kick start (no hand)": {"scenario": ['scenario.start="kick"', "scenario.init_speed=0.69",
                                          "scenario.hand.release=-1.0"]},
    # not departures: paper.toml's settings of before 2026-12-18 (evening), for the A/B that chose them
    "roll at the vertical (rocker_offset 0)": {"rocker_offset": 0.0},
    "rocker_offset 0, f(0) 150 N": {"rocker_offset": 0.0, "f_init": 150.0},
    "arms 0.5 x 40 N m/rad, step_width 0.03 (legs touch)": {"arm_swing": 0.5, "kp_arm": 40.0, "step_width": 0.03},
    "all departures": {"flat_foot": 1.0, "comp_full_waist": 1.0, "k_speed_place": 0.2, "land_from_com": 1.0,
                       "push_sweep": 1.0, "push_max_time": 0.12, "push_min_time": 10.0,
                       "torso_pitch": 0.03, "push_lead_force": 75.0, "k_yaw_slip": 1.0, "k_yaw_swing": 1.0,
                       "k_cop_cp": 0.5},
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--only", action="append", default=[], help="run only these variants (repeatable)")
    ap.add_argument("--no-pad", action="store_true",
                    help="run the batch as it is (default: padded to a power of two, which on a CPU costs time)")
    ap.add_argument("--progress", action="store_true", help="a line per simulated second (wall time)")
    ap.add_argument("--out", required=True, help="output prefix: PREFIX.csv and PREFIX.md")
    a = ap.parse_args(argv)
    unknown = [o for o in a.only if o not in VARIANTS]
    if unknown:
        ap.error(f"unknown variant(s) {unknown}; the variants are: " + ", ".join(repr(v) for v in VARIANTS))

    from mjx_walk import atomic, cli, config, engine

    cli.xla_gpu_defaults()
    names = [n for n in VARIANTS if not a.only or n in a.only]
    n = a.seeds * len(names)
    cfg = config.load(a.config, a.set + [f"scenario.walkers={n}", f"scenario.duration={a.duration}"])
    engine.enable_compilation_cache()
    import jax.numpy as jnp

    eng = engine.Engine(cfg)
    params = eng.batch_params(cfg)
    # walker v * seeds + k: variant v, seed scenario.seed + k (the same seeds for every variant)
    seeds = (cfg.scenario.seed + np.tile(np.arange(a.seeds), len(names))).astype(np.uint32)
    import jax

    for v, name in enumerate(names):  # scenario variants: their rows' walker parameters from their config
        if "scenario" in VARIANTS[name]:
            alt = eng.batch_params(config.load(a.config, a.set + VARIANTS[name]["scenario"] + [
                f"scenario.walkers={n}", f"scenario.duration={a.duration}"]))
            rows_v = slice(v * a.seeds, (v + 1) * a.seeds)
            params = jax.tree.map(lambda b, x: jnp.asarray(b).at[rows_v].set(jnp.asarray(x)[rows_v]), params, alt)
    ctrl = params.ctrl
    over = {}
    for v, name in enumerate(names):
        for key, val in VARIANTS[name].items():
            if key == "scenario":
                continue
            col = over.setdefault(key, np.asarray(getattr(ctrl, key)).copy())
            col[v * a.seeds:(v + 1) * a.seeds] = val
    ctrl = dataclasses.replace(ctrl, **{k: jnp.asarray(v, jnp.float32) for k, v in over.items()})
    params = params.replace(ctrl=ctrl, seed=jnp.asarray(seeds))
    t0 = time.perf_counter()
    progress = None
    if a.progress:
        progress = lambda t, T, w: print(f"[ab] {t:.0f}/{T:.0f} s simulated, {w:.0f} s wall", flush=True)
    cut = None
    try:
        res = eng.run(params, a.duration, progress=progress, pad=not a.no_pad)
    except engine.Interrupted as e:  # SIGINT (a deadline's `timeout -s INT`): the table so far, marked
        if e.result is None:
            raise
        res, cut = e.result, e.result.ticks * cfg.sim.control_dt
        print(f"[ab] interrupted at {cut:.0f} s of {a.duration:g} s: writing the walkers so far", flush=True)
    wall = time.perf_counter() - t0
    rows = []
    for i, r in enumerate(res.rows):
        rows.append({"variant": names[i // a.seeds], "seed": int(seeds[i]), **r})
    table = markdown(rows, names, header(a, cfg, wall, len(rows), cut))
    atomic.write_table_atomic(a.out, rows, table)
    print(table)
    return 0


def header(a, cfg, wall, n_rows, cut=None) -> list[str]:
    """The command line and the run's settings, the lines above the table."""
    import jax

    return [f"`python scripts/ab_switches.py {a.config} --seeds {a.seeds} --duration {a.duration:g}"
            + "".join(f" --set {s}" for s in a.set) + "".join(f' --only "{o}"' for o in a.only)
            + (" --no-pad" if a.no_pad else "")
            + f"` ({n_rows} walkers, {wall:.0f} s on "
            f"{jax.devices()[0].device_kind}; physics step {cfg.sim.timestep * 1e3:g} ms, "
            f"{cfg.sim.iterations} solver iterations; steady window from {cfg.scenario.steady_window_start:g} s)",
            "" if cut is None else f"\n**Cut off at {cut:.0f} s of {a.duration:g} s** (the metrics cover 0-{cut:.0f} s).\n"]


def markdown(rows, names, head: list[str]) -> str:
    """One table row per variant; batch figures over every walker (errors over the standing ones)."""
    nan = float("nan")
    lines = list(head) + [
             "| variant | standing | falls at (s) | worst step % (max over standing) | RMS % (mean) | "
             "push dir. err. ° | unloaded ms (longest) | timer share | heel / toe / flat in SSP | "
             "legs apart, mm (min) | 1 s band, m/s | impulse share |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name in names:
        rs = [r for r in rows if r["variant"] == name]
        up = [r for r in rs if not r["fell"]]
        f = lambda k, rr=up: np.nanmean([r[k] for r in rr]) if rr else nan
        lo = lambda k: np.nanmin([r[k] for r in up]) if up else nan  # over the standing walkers
        hi = lambda k: np.nanmax([r[k] for r in up]) if up else nan
        worst = np.nanmax([r["speed_err_max"] for r in up]) if up else nan
        falls = sorted(round(r["t_fall"], 1) for r in rs if r["fell"])
        lines.append(
            f"| {name} | {len(up)}/{len(rs)} | {', '.join(map(str, falls[:6])) + (' ...' if len(falls) > 6 else '') or '-'} "
            f"| {worst * 100:.1f} | {f('speed_err_rms') * 100:.2f} | {f('push_dir_err_mean_deg'):.1f} "
            f"| {f('unload_longest_s') * 1e3:.0f} | {f('push_timer_share', rs):.2f} "
            f"| {f('ssp_heel_share', rs):.2f} / {f('ssp_toe_share', rs):.2f} / {f('ssp_flat_share', rs):.2f} "
            + (f"| {lo('leg_gap_min') * 1e3:+.1f} | {lo('speed_1s_min'):.3f}-{hi('speed_1s_max'):.3f} "
               f"| {f('push_impulse_ratio'):.2f} |" if up else "| - | - | - |"))
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
