"""Command line: ``mjx-walk run|model|...``. The edge of the program: files, printing, progress."""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time


def _quiet_imports():
    # MJX tries to import NVIDIA Warp at import time and logs when it is absent; not our concern.
    logging.getLogger().setLevel(logging.ERROR)
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")


def xla_gpu_defaults() -> str:
    """XLA flags for the GPU unless the user set them: the autotuner off (docs/benchmarks.md).

    With XLA's default autotuning, compiling a rollout on an H100 took minutes for some programs
    (physics only at 32 768 walkers, twice; the ls_iterations = 2 walker) and ~10 s with
    ``--xla_gpu_autotune_level=0``, at the same speed within 1 %. Set
    ``XLA_FLAGS=--xla_gpu_autotune_level=4`` to get XLA's default back. No effect on CPUs.
    """
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_gpu_autotune_level" not in flags:
        flags = (flags + " --xla_gpu_autotune_level=0").strip()
        os.environ["XLA_FLAGS"] = flags
    return flags




class UsageError(Exception):
    """Bad input from the user: printed without a traceback, exit status 2."""


def _load_config(path, sets):
    from mjx_walk import config, configio

    try:
        return config.load(path, sets)
    except configio.ConfigError as e:
        raise UsageError(f"config error: {e}") from None


def _progress(sim_t, total, wall):
    rate = sim_t / max(wall, 1e-9)
    left = (total - sim_t) / max(rate, 1e-9)
    print(f"\r  simulated {sim_t:7.1f}/{total:.1f} s  ({rate:5.2f} sim-s/s, {left:5.0f} s left)",
          end="", file=sys.stderr, flush=True)
    if sim_t >= total:
        print(file=sys.stderr)


def format_table(rows: list[dict], cols: list[str]) -> str:
    """Plain-text table of selected columns."""
    def fmt(v):
        if isinstance(v, bool):
            return "yes" if v else "no"
        if isinstance(v, float):
            return f"{v:.3f}" if abs(v) < 1e4 else f"{v:.3g}"
        return str(v)

    cells = [[fmt(r.get(c, "")) for c in cols] for r in rows]
    widths = [max(len(c), *(len(x[i]) for x in cells)) for i, c in enumerate(cols)]
    line = "  ".join(c.rjust(w) for c, w in zip(cols, widths))
    out = [line, "-" * len(line)]
    out += ["  ".join(x.rjust(w) for x, w in zip(row, widths)) for row in cells]
    return "\n".join(out)


SUMMARY_COLS = ["walker", "fell", "t_fall", "distance", "steps", "speed_err_mean", "speed_err_max", "speed_err_rms",
                "step_length_mean", "push_dir_err_mean_deg", "cap_activations", "push_timer_share",
                "ssp_toe_share", "cost_of_transport"]


def cmd_run(a) -> int:
    """Run a scenario and print/save per-walker metrics."""
    from mjx_walk import configio

    sets = list(a.set)
    if a.walkers is not None:
        sets.append(f"scenario.walkers={a.walkers}")
    if a.duration is not None:
        sets.append(f"scenario.duration={a.duration}")
    if a.record is not None:
        sets.append(f"output.record={a.record}")
    cfg = _load_config(a.config, sets)
    from mjx_walk import engine

    engine.enable_compilation_cache()
    import jax

    eng = engine.Engine(cfg)
    params = eng.batch_params(cfg)
    record = cfg.output.record or (1 if a.figure else 0)
    record_hz = cfg.output.record_hz
    if a.figure and not any(x.startswith("output.record_hz") for x in sets):
        record_hz = max(record_hz, 250.0)  # Fig. 7e needs a few frames inside each double support
    print(f"mjx-walk run: {cfg.scenario.walkers} walker(s), {cfg.scenario.duration:g} s simulated, "
          f"dt {cfg.sim.timestep * 1e3:g} ms, control {1 / cfg.sim.control_dt:g} Hz, "
          f"device {jax.devices()[0].platform}", file=sys.stderr)
    res = eng.run(params, cfg.scenario.duration, record=record, record_hz=record_hz,
                  progress=_progress if cfg.scenario.duration >= 5 else None)
    steps = res.ticks * cfg.scenario.walkers
    print(format_table(res.rows, SUMMARY_COLS))
    n_fell = sum(r["fell"] for r in res.rows)
    print(f"\n{cfg.scenario.walkers - n_fell}/{cfg.scenario.walkers} walkers standing after "
          f"{cfg.scenario.duration:g} s; "
          f"{'load' if eng.exec_cache.get('segment') == 'hit' else 'compile'}+first {res.compile_s:.1f} s, "
          f"total {res.wall_s:.1f} s, "
          f"{steps / max(res.wall_s - res.compile_s, 1e-9):,.0f} walker-ticks/s")
    out = a.out or os.path.join("runs", time.strftime("%Y%m%d-%H%M%S"))
    os.makedirs(out, exist_ok=True)
    meta = {"config": configio.to_dict(cfg), "config_path": a.config, "overrides": sets,
            "walkers": res.rows, "wall_s": res.wall_s, "compile_s": res.compile_s,
            "ticks": res.ticks, "device": str(jax.devices()[0])}
    with open(os.path.join(out, "metrics.json.tmp"), "w") as f:
        json.dump(meta, f, indent=1, default=float)
    os.replace(os.path.join(out, "metrics.json.tmp"), os.path.join(out, "metrics.json"))
    if res.frames is not None:
        import numpy as np

        np.savez_compressed(os.path.join(out, "trajectory.npz"),
                            **{k: v for k, v in _flatten(res.frames).items()})
    if a.figure:
        from mjx_walk import report

        report.fig7(res.frames, cfg, a.figure)
        print(f"figure: {a.figure}")
    print(f"wrote {os.path.join(out, 'metrics.json')}")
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
    p = argparse.ArgumentParser(prog="mjx-walk", description=(
        "GPU-batched experiments with the ground-push humanoid walking controller (MuJoCo MJX)."))
    sub = p.add_subparsers(dest="cmd", required=True)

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
    r.add_argument("--out", help="output directory (default runs/<timestamp>)")
    r.add_argument("--figure", help="draw the paper's Fig. 7 panels to this PNG (records walker 0)")
    r.set_defaults(func=cmd_run)

    m = sub.add_parser("model", help="write the generated MJCF (open it in MuJoCo's viewer)")
    common(m, config_required=False)
    m.add_argument("--xml", required=True, help="output file, or - for stdout")
    m.set_defaults(func=cmd_model)

    # Subcommands that live in their own edge modules (each has register(subparsers)).
    import importlib

    for name in ("sweep_cli", "view_cli", "bench"):
        try:
            mod = importlib.import_module(f"mjx_walk.{name}")
        except ModuleNotFoundError as e:
            if e.name != f"mjx_walk.{name}":
                raise
            continue
        mod.register(sub)
    return p


def main(argv=None) -> int:
    """Entry point of the ``mjx-walk`` console script."""
    _quiet_imports()
    xla_gpu_defaults()  # before JAX starts its backend
    parser = build_parser()
    a = parser.parse_args(argv)
    if getattr(a, "config", None) and not os.path.exists(a.config):
        print(f"mjx-walk: config file not found: {a.config}", file=sys.stderr)
        return 2
    if isinstance(getattr(a, "walkers", None), int) and a.walkers < 1:
        print("mjx-walk: --walkers must be >= 1", file=sys.stderr)
        return 2
    try:
        return a.func(a)
    except UsageError as e:
        print(f"mjx-walk: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
