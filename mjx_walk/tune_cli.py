"""The ``mjx-walk tune`` subcommand (an edge module: files, progress, the objective plot)."""

from __future__ import annotations

import os
import shlex
import sys
from pathlib import Path

from mjx_walk import inputs


def register(sub) -> None:
    """Add ``tune`` to the ``mjx-walk`` parser."""
    t = sub.add_parser(
        "tune", help="CMA-ES over chosen controller gains (a tune spec, e.g. sweeps/tune_*.toml)",
        description="Search the gains a tune spec names with CMA-ES (evosax): every generation, "
                    "the population times every case's seeds runs as one batch. Writes "
                    "DIR/state.npz (resumable, bit for bit), DIR/history.csv (best/median/mean "
                    "objective per generation), DIR/generations/gen-NNNNN.parquet (every walker's "
                    "row), DIR/tuned.toml (the base config with the best gains) and "
                    "DIR/objective.png. The objective ranks any fall below any walker that stays "
                    "up (mjx_walk/tune/, docs/tune.md).")
    t.add_argument("spec", help="tune spec (TOML)")
    t.add_argument("--out", required=True, metavar="DIR", help="output directory")
    t.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value for every case, over the spec's base and "
                        "[settings], e.g. --set sim.impl=\"warp\" (repeatable; a --resume must "
                        "repeat them: they are part of the tune's digest)")
    t.add_argument("--resume", action="store_true", help="continue the tune already in DIR")
    t.add_argument("--generations", type=inputs.count(1), metavar="G",
                   help="stop after generation G in all (default: the spec's); a later --resume "
                        "with a larger G continues the same search")
    t.add_argument("--devices", type=inputs.devices, default=None, metavar="N|all",
                   help="shard each generation's walkers over the first N local devices")
    t.add_argument("--dry-run", action="store_true",
                   help="check the spec, print the walkers per generation, run nothing")
    t.set_defaults(func=cmd_tune)


def plot_history(hist: list[dict], path: str | os.PathLike, title: str = "",
                 baseline: dict | None = None) -> None:
    """Objective per generation (best, median, best so far; the start gains' objective on
    generation 0's draw as a line) to a PNG (log scale)."""
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mjx_walk.tune import J_FALL

    g = [h["generation"] for h in hist]
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    ax.plot(g, [h["median"] for h in hist], "-", color="0.6", label="median of the generation")
    ax.plot(g, [h["best"] for h in hist], "o-", ms=3, label="best of the generation")
    ax.plot(g, [h["best_so_far"] for h in hist], "k--", label="best so far")
    if baseline:
        ax.axhline(baseline["objective_draw0"], color="tab:green", lw=1.0,
                   label="start gains (generation 0's draw)")
    ax.axhline(J_FALL, color="tab:red", lw=0.8, ls=":")
    # the note sits on the line, inside the axes (x in axes fraction, y in data): whether every
    # candidate fell (all above J_FALL) or none did, it never pushes the axes out of the figure
    ax.annotate("above the dotted line: a walker fell", xy=(0.01, J_FALL),
                xycoords=("axes fraction", "data"), va="bottom", color="tab:red", fontsize=8)
    ax.set_yscale("log")
    lo, hi = ax.get_ylim()
    if lo > J_FALL * 0.97:  # every candidate lost a walker: keep the line (and its note) in view
        ax.set_ylim(J_FALL * 0.97, hi)
    ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    fmt = matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}")
    ax.yaxis.set_major_formatter(fmt)
    lo, hi = ax.get_ylim()
    # minor labels only inside one decade (else they crowd the axis)
    ax.yaxis.set_minor_formatter(fmt if hi / max(lo, 1e-12) < 10 else matplotlib.ticker.NullFormatter())
    ax.set_xlabel("generation")
    ax.set_ylabel("objective (lower is better)")
    ax.set_title(title or "mjx-walk tune")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _plot(out, name: str) -> dict:
    """Draw DIR/objective.png from the finished generations (if any); the tune's manifest."""
    from mjx_walk import sweep, tune

    hist = tune.read_history(out)
    rdir = sweep.RunDir(out, tune.MANIFEST, tune.TuneError, "tune")
    man = rdir.read_manifest() if rdir.has_manifest() else {}
    if hist:
        try:
            plot_history(hist, Path(out) / "objective.png", f"mjx-walk tune {name}", man.get("baseline"))
        except ImportError as e:  # a GPU host without matplotlib: the tune itself is complete
            print(f"mjx-walk tune: objective.png not drawn ({e}); history.csv holds its numbers",
                  file=sys.stderr)
    return man


def _resume_cmd(a) -> str:
    cmd = ["mjx-walk", "tune", a.spec, "--out", a.out, "--resume"]
    for kv in a.set:
        cmd += ["--set", kv]
    if a.generations is not None:
        cmd += ["--generations", str(a.generations)]
    if a.devices is not None:
        cmd += ["--devices", str(a.devices)]
    return shlex.join(cmd)


def cmd_tune(a) -> int:
    """Run or resume a tune; exit 2 on a bad spec or a refused directory."""
    import dataclasses

    from mjx_walk import tune

    try:
        spec = tune.load_tune_spec(a.spec, a.set)
    except tune.TuneSpecError as e:
        print(f"mjx-walk tune: spec error: {e}", file=sys.stderr)
        return 2
    if a.generations is not None:
        spec = dataclasses.replace(spec, generations=a.generations)
    print(f"mjx-walk tune {spec.name}: {len(spec.gains)} gains, population {spec.population}, "
          f"{spec.walkers_per_candidate} walkers per candidate ({len(spec.cases)} case(s)) = "
          f"{spec.batch} walkers x {spec.duration:g} s a generation, {spec.generations} generations",
          file=sys.stderr)
    from mjx_walk.engine import batch_bucket

    padded = batch_bucket(spec.batch)  # the engine runs a batch padded to a power of two
    if padded > spec.batch:
        print(f"mjx-walk tune: note: {spec.batch} walkers run as a batch of {padded}: a population "
              f"of {padded // spec.walkers_per_candidate} would cost the same"
              if padded % spec.walkers_per_candidate == 0 else
              f"mjx-walk tune: note: {spec.batch} walkers run as a batch of {padded}", file=sys.stderr)
    if a.dry_run:
        print(spec.batch)
        return 0
    if not (a.resume and not os.path.isdir(a.out)):
        try:
            inputs.make_out_dir(a.out)
        except inputs.InputError as e:
            print(f"mjx-walk tune: {e}", file=sys.stderr)
            return 2
    from mjx_walk import engine
    from mjx_walk.progress import Reporter

    try:
        res = tune.run_tune(spec, a.out, resume=a.resume, devices=a.devices,
                            progress=Reporter(quiet=getattr(a, "quiet", False)))
    except (tune.TuneError, engine.DeviceError) as e:
        print(f"mjx-walk tune: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"mjx-walk tune: cannot write into {a.out}: {e.strerror or e}; the generations "
              f"finished are kept; once it can be written, resume: {_resume_cmd(a)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        _plot(a.out, spec.name)  # of the generations finished
        print(f"\nmjx-walk tune: interrupted; the generation being run was discarded, the ones "
              f"finished are kept in {a.out} (objective.png drawn from them); to resume: "
              f"{_resume_cmd(a)}", file=sys.stderr)
        return 130
    man = _plot(a.out, spec.name)
    if man.get("baseline"):
        print(f"mjx-walk tune: the start gains scored {man['baseline']['objective_draw0']:.6g} on "
              f"generation 0's draw", file=sys.stderr)
    b = res.best
    vals = "  ".join(f"{k}={v:.6g}" for k, v in b["values"].items())
    print(f"mjx-walk tune: {len(res.generations_run)} generation(s) run in {res.wall_s:.1f} s; best "
          f"objective {b['objective']:.6g} (generation {b['generation']}): {vals}", file=sys.stderr)
    print(f"tuned config: {res.config_path}  history: {Path(a.out) / 'history.csv'}  "
          f"plot: {Path(a.out) / 'objective.png'}")
    return 0
