"""Command line: ``mjx-walk run|model|...``. The edge of the program: files, printing, progress."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys

from mjx_walk import inputs
from mjx_walk.errors import UserError


def xla_gpu_defaults() -> str:
    """XLA flags for the GPU unless the user set them (``mjx_walk.runtime.xla_gpu_defaults``)."""
    from mjx_walk import runtime

    return runtime.xla_gpu_defaults()


class UsageError(UserError):
    """Bad input from the user: printed without a traceback, exit status 2."""


def _load_config(path, sets):
    from mjx_walk import config, configio

    try:
        return config.load(path, sets)
    except configio.ConfigError as e:
        raise UsageError(f"config error: {e}") from None


def format_table(rows: list[dict], cols: list[str]) -> str:
    """The run summary's table (three decimals; mjx_walk.tables)."""
    from mjx_walk.tables import format_table as table

    return table(rows, cols, float_fmt=lambda v: f"{v:.3f}" if abs(v) < 1e4 else f"{v:.3g}")


SUMMARY_COLS = ["walker", "fell", "t_fall", "distance", "steps", "speed_err_mean", "speed_err_max", "speed_err_rms",
                "step_length_mean", "push_dir_err_mean_deg", "cap_activations", "push_timer_share",
                "ssp_toe_share", "cost_of_transport"]


def _reporter(a):
    from mjx_walk.progress import Reporter

    return Reporter(quiet=getattr(a, "quiet", False))


def compile_note(eng) -> str:
    """How the rollout program was obtained in this process: compiled, loaded, or already in memory."""
    how = eng.exec_cache.get("segment")
    return {"hit": "loaded from the program store", "miss": "compiled (now stored)",
            "off": "compiled (program store off)", "unstored": "compiled (via JAX's cache)",
            "unsupported": "compiled (cannot be stored)",
            "unsigned": "compiled (not stored: the store's key is not private)"}.get(how, "compiled")


def cmd_run(a) -> int:
    """Run a scenario and print/save per-walker metrics."""
    sets = list(a.set)
    if a.walkers is not None:
        sets.append(f"scenario.walkers={a.walkers}")
    if a.duration is not None:
        sets.append(f"scenario.duration={a.duration}")
    if a.record is not None:
        sets.append(f"output.record={a.record}")
    ui = _reporter(a)
    if a.figure:
        inputs.check_file_target(a.figure, "--figure", formats=inputs.FIGURE_FORMATS)
    with ui.stage("starting (importing JAX and MuJoCo)"):
        cfg = _load_config(a.config, sets)
        from mjx_walk import configio, engine

        try:
            n_dev = engine.resolve_devices(a.devices)  # before the run folder is claimed
        except engine.DeviceError as e:
            raise UsageError(str(e)) from None
        out = inputs.claim_run_dir(a.out, force=a.force)  # before the simulation, not after

        import jax

    sc = cfg.scenario
    if sc.steady_window_start >= sc.duration:
        ui.line(f"warning: the steady window starts at {sc.steady_window_start:g} s, at or after the end "
                f"of this {sc.duration:g} s run: the speed-error and step metrics will be empty "
                f"(set scenario.steady_start, or a longer --duration)")
    record = cfg.output.record or (1 if a.figure else 0)
    record_hz = cfg.output.record_hz
    if a.figure and not any(x.startswith("output.record_hz") for x in sets):
        record_hz = max(record_hz, 250.0)  # Fig. 7e needs a few frames inside each double support
    ui.line(f"mjx-walk run: {sc.walkers} walker(s), {sc.duration:g} s simulated, "
            f"dt {cfg.sim.timestep * 1e3:g} ms, control {1 / cfg.sim.control_dt:g} Hz, "
            f"device {jax.devices()[0].platform}")
    with ui.stage("building the model"):
        eng = engine.Engine(cfg, devices=n_dev)
        params = eng.batch_params(cfg)
    bar = ui.rollout()
    interrupted = False
    try:
        res = eng.run(params, sc.duration, record=record, record_hz=record_hz, progress=bar,
                      stage=ui.stage)
    except engine.Interrupted as e:
        bar.close()
        if e.result is None:
            raise KeyboardInterrupt from None
        res, interrupted = e.result, True
    bar.close()
    t_done = res.ticks * cfg.sim.control_dt
    steps = res.ticks * sc.walkers
    rows = res.rows
    print(format_table(rows, SUMMARY_COLS))
    n_div = int(res.metrics["diverged"].sum())
    n_fell = int((res.metrics["fell"] & ~res.metrics["diverged"]).sum())
    print(f"\n{sc.walkers - n_fell - n_div}/{sc.walkers} walkers standing"
          f"{f', {n_div} diverged' if n_div else ''} after {t_done:g} s"
          f"{' (interrupted)' if interrupted else ''}; "
          f"rollout {compile_note(eng)}: {res.compile_s:.1f} s, "
          f"total {res.wall_s:.1f} s, "
          f"{steps / max(res.wall_s - res.compile_s, 1e-9):,.0f} walker-ticks/s")
    missing = {m for m in res.metrics["missing"] if m}
    for m in sorted(missing):
        print(f"not computed: {m}")
    meta = {"config": configio.to_dict(cfg), "config_path": a.config, "overrides": sets,
            "walkers": rows, "wall_s": res.wall_s, "compile_s": res.compile_s,
            "program": eng.exec_cache.get("segment"), "ticks": res.ticks, "simulated_s": t_done,
            "interrupted": interrupted, "device": str(jax.devices()[0])}
    from mjx_walk.atomic import write_json_atomic

    write_json_atomic(os.path.join(out, "metrics.json"), meta)
    if res.frames is not None:
        import numpy as np

        np.savez_compressed(os.path.join(out, "trajectory.npz"),
                            **{k: v for k, v in _flatten(res.frames).items()})
    if a.figure and not interrupted:
        from mjx_walk import fig7

        fig7.figure(res.frames, cfg, a.figure)
        print(f"figure: {a.figure}")
    print(f"wrote {os.path.join(out, 'metrics.json')}")
    if interrupted:
        print(f"mjx-walk: interrupted at {t_done:g} s simulated; the metrics so far are in {out}",
              file=sys.stderr)
        return 130
    return 0


def _flatten(frames, prefix=""):
    import dataclasses

    out = {}
    for f in dataclasses.fields(frames):
        v = getattr(frames, f.name)
        if dataclasses.is_dataclass(v):
            out.update(_flatten(v, prefix + f.name + "."))
        else:
            out[prefix + f.name] = v
    return out


def cmd_model(a) -> int:
    """Write the generated MJCF."""
    cfg = _load_config(a.config, a.set)
    from mjx_walk import robot

    if a.xml != "-":
        inputs.check_file_target(a.xml, "--xml")
    xml = robot.to_xml(cfg.robot, cfg.sim.physics())
    if a.xml == "-":
        sys.stdout.write(xml)
    else:
        with open(a.xml, "w") as f:
            f.write(xml)
        m = robot.build_model(cfg.robot, cfg.sim.physics())
        print(f"wrote {a.xml}: {m.nv} DoF, {m.nu} actuators, {m.body_mass.sum():.2f} kg, "
              f"{m.nbody - 1} bodies, {m.ngeom} geoms")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``mjx-walk`` argument parser."""
    p = inputs.Parser(prog="mjx-walk", description=(
        "GPU-batched experiments with the ground-push humanoid walking controller (MuJoCo MJX)."))
    p.add_argument("--version", action="store_true", help="print the versions and exit")
    p.add_argument("--verbose", action="store_true",
                   help="print native log lines (XLA's compile messages) instead of keeping them "
                        "under <cache root>/logs")
    p.add_argument("--quiet", action="store_true", help="no progress or stage lines on stderr")
    sub = p.add_subparsers(dest="cmd")

    def common(sp, config_required=True):
        if config_required:
            sp.add_argument("config", help="TOML config (see configs/)")
        else:
            sp.add_argument("config", nargs="?", default=None, help="TOML config (default: built-in defaults)")
        sp.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config value, e.g. --set controller.k1=40 (repeatable)")

    r = sub.add_parser("run", help="run a scenario, print a per-walker summary, write metrics.json")
    common(r)
    r.add_argument("--walkers", type=int, help="number of parallel walkers (scenario.walkers)")
    r.add_argument("--duration", type=float, help="simulated seconds (scenario.duration)")
    r.add_argument("--record", type=int, help="record the trajectory of the first N walkers")
    r.add_argument("--devices", type=inputs.devices, default=None, metavar="N|all",
                   help="shard the walkers over the first N local devices (default: one)")
    r.add_argument("--out", help="output directory (default runs/<timestamp>)")
    r.add_argument("--force", action="store_true",
                   help="replace the results of an earlier run in --out (refused otherwise)")
    r.add_argument("--figure", help="draw the paper's Fig. 7 panels to this PNG (records walker 0)")
    r.set_defaults(func=cmd_run)

    m = sub.add_parser("model", help="write the generated MJCF (open it in MuJoCo's viewer)")
    common(m, config_required=False)
    m.add_argument("--xml", required=True, help="output file, or - for stdout")
    m.set_defaults(func=cmd_model)

    # Subcommands that live in their own edge modules (each has register(subparsers)).
    import importlib

    for name in ("sweep_cli", "tune_cli", "view_cli", "bench", "ledger_cli", "check_cli"):
        try:
            mod = importlib.import_module(f"mjx_walk.{name}")
        except ModuleNotFoundError as e:
            if e.name != f"mjx_walk.{name}":
                raise
            continue
        mod.register(sub)
    for sp in sub.choices.values():  # also accepted after the subcommand
        sp.add_argument("--verbose", action="store_true", default=argparse.SUPPRESS,
                        help="print native log lines (XLA's compile messages)")
        sp.add_argument("--quiet", action="store_true", default=argparse.SUPPRESS,
                        help="no progress or stage lines on stderr")
    return p


def _version() -> str:
    import importlib.metadata as md

    import mjx_walk

    parts = [f"mjx_walk {mjx_walk.__version__}"]
    for dist in ("mujoco", "mujoco-mjx", "jax", "jaxlib"):
        try:
            parts.append(f"{dist} {md.version(dist)}")
        except md.PackageNotFoundError:
            parts.append(f"{dist} (not installed)")
    return ", ".join(parts)


def main(argv=None) -> int:
    """Entry point of the ``mjx-walk`` console script.

    Called without ``argv`` (the console script, ``python -m mjx_walk``), native log lines
    (XLA's slow-compile banner, absl warnings) go to a file under ``<cache root>/logs`` unless
    ``--verbose``; Ctrl-C anywhere prints one line and exits with status 130.
    """
    from mjx_walk import runtime

    parser = build_parser()
    a = parser.parse_args(argv)
    if a.version:
        print(_version())
        return 0
    if a.cmd is None:
        parser.print_usage(sys.stderr)
        print("mjx-walk: a subcommand is required (run, model, sweep, report, tune, view, bench, ledger, check)", file=sys.stderr)
        return 2
    log = runtime.setup(verbose=a.verbose, console=argv is None)  # before JAX starts its backend
    if getattr(a, "config", None) and not os.path.exists(a.config):
        print(f"mjx-walk: config file not found: {a.config}", file=sys.stderr)
        return 2
    if isinstance(getattr(a, "walkers", None), int) and a.walkers < 1:
        print("mjx-walk: --walkers must be >= 1", file=sys.stderr)
        return 2
    try:
        return a.func(a)
    except UserError as e:  # every error the user can fix (mjx_walk.errors): one line, status 2
        print(f"mjx-walk: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\nmjx-walk: interrupted (Ctrl-C)", file=sys.stderr)
        return 130
    finally:
        if log and os.path.exists(log) and os.path.getsize(log) == 0:
            with contextlib.suppress(OSError):
                os.unlink(log)


if __name__ == "__main__":
    sys.exit(main())
