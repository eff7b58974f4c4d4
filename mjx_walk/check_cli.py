"""``mjx-walk check CONFIG``: one walker on MJX against MuJoCo C, the same controller (mjx_walk.check)."""

from __future__ import annotations

import os


def register(sub) -> None:
    """Add the ``check`` subcommand."""
    from mjx_walk import inputs

    p = sub.add_parser("check", help="run one walker on MJX and on MuJoCo C with the same controller; "
                                     "compare positions, speed, phases and contact forces per time window")
    p.add_argument("config", help="TOML config (see configs/)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value, e.g. --set controller.k1=40 (repeatable)")
    p.add_argument("--duration", type=inputs.finite(0.0, 600.0), default=3.0,
                   help="simulated seconds (default 3; the MuJoCo C side runs 60-120 ticks/s on a 2-core CPU)")
    p.add_argument("--seed", type=inputs.count(0, 2**32 - 1), help="the walker's seed (default: scenario.seed)")
    p.add_argument("--out", help="write DIR/check.json (per signal and window: max, RMS, tolerance, result)")
    p.set_defaults(func=cmd_check)


def cmd_check(a) -> int:
    from mjx_walk import inputs
    from mjx_walk.cli import _load_config, _reporter

    sets = list(a.set) + ["scenario.walkers=1", f"scenario.duration={a.duration}"]
    if a.seed is not None:
        sets.append(f"scenario.seed={a.seed}")
    ui = _reporter(a)
    with ui.stage("starting (importing JAX and MuJoCo)"):
        cfg = _load_config(a.config, sets)
        from mjx_walk import check, configio, engine

    if a.out:
        inputs.make_out_dir(a.out)  # before the simulation, not after
    ui.line(f"mjx-walk check: walker seed {cfg.scenario.seed}, {a.duration:g} s on MJX and on MuJoCo C, "
            f"dt {cfg.sim.timestep * 1e3:g} ms, {cfg.sim.solver} x {cfg.sim.iterations}")
    bar = ui.rollout()
    try:
        got = check.run_check(cfg, a.duration, stage=ui.stage, progress=bar)
    finally:
        bar.close()
    rep = got["report"]
    print(check.table(rep))
    sw = rep["switches"]
    first = [f"{x[0]:.3f}" for x in sw["mjx"][:check.N_SWITCHES]]
    print(f"\nphase switches: {sw['matched']} of {len(sw['mjx'])} (MJX) / {len(sw['c'])} (C) paired"
          + (f", time differences up to {max(map(abs, sw['dt'])) * 1e3:.3g} ms" if sw["dt"] else "")
          + (f"; the first unpaired one at {sw['first_mismatch']:.3f} s" if sw["first_mismatch"] is not None else "")
          + f"\n  the first {len(first)} on MJX at {', '.join(first)} s")
    print(f"MJX {rep['wall_s']['mjx']:.1f} s (+ {rep['wall_s']['mjx_compile']:.1f} s compiling or loading), "
          f"MuJoCo C + JAX controller {rep['wall_s']['c']:.1f} s; "
          f"{'all signals within tolerance' if rep['pass'] else 'some signals out of tolerance (*)'}")
    if a.out:
        from mjx_walk.sweep import write_json_atomic

        path = os.path.join(a.out, "check.json")
        write_json_atomic(path, {"config": configio.to_dict(cfg), "config_path": a.config, "overrides": sets,
                                 "duration": a.duration, "tolerances": {k: {str(w): list(v) for w, v in lim.items()}
                                                                        for k, lim in check.TOLERANCES.items()},
                                 **rep})
        print(f"wrote {path}")
    return 0 if rep["pass"] else 1
