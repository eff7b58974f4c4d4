"""``mjx-walk view``: re-simulate chosen walkers with trajectory capture and stream them to Rerun.

Two forms::

    mjx-walk view CONFIG.toml [--duration S] [--walkers N] [--set k=v ...]
    mjx-walk view SWEEP_DIR (--walker ID ... | --best N | --worst N | --where EXPR) [--metric M]

Sinks (any combination): ``--save FILE.rrd``, ``--connect [URL]`` (a running viewer),
``--serve`` (gRPC server + web viewer, blocks until Ctrl-C), ``--spawn`` (native viewer; the
default when a display exists). ``--png FILE`` also writes a MuJoCo-rendered strip of frames.

A sweep directory is read through :class:`mjx_walk.sweep.store.SweepStore` (the layout is
described there); rows are chosen and their configs rebuilt by :mod:`mjx_walk.sweep.select`.
"""

from __future__ import annotations

import os
import sys
import time

from mjx_walk import inputs
from mjx_walk.errors import UserError

DEFAULT_CONNECT = "rerun+http://127.0.0.1:9876/proxy"


class ViewError(UserError):
    """A user-facing error of ``mjx-walk view`` (printed, exit code 2)."""


def register(sub) -> None:
    """Add the ``view`` subcommand to ``mjx-walk``'s subparsers."""
    v = sub.add_parser(
        "view", help="re-simulate walkers (from a config or a sweep) and stream them to Rerun",
        description=("Re-simulate walkers deterministically with trajectory capture and log them "
                     "to Rerun: robot geometry, body poses, contact forces, the push, and the "
                     "paper's Fig. 7 time series, under walkers/<id>/..."))
    v.add_argument("config", metavar="CONFIG_OR_SWEEP_DIR",
                   help="TOML config (see configs/) or a sweep's output directory")
    v.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value (applied on top of each chosen walker's config)")
    v.add_argument("--duration", type=inputs.finite(0.0, 86400.0), help="simulated seconds (default: the config's)")
    v.add_argument("--walkers", type=inputs.count(1), help="config form: number of walkers (seeds seed, seed+1, ...)")
    g = v.add_argument_group("sweep form (choosing walkers from DIR's rows)")
    g.add_argument("--walker", type=int, action="append", default=[], metavar="ID",
                   help="the walker with this id (repeatable)")
    g.add_argument("--best", type=inputs.count(1), metavar="N", help="the N best by --metric (non-fallen first)")
    g.add_argument("--worst", type=inputs.count(1), metavar="N", help="the N worst by --metric (fallen first)")
    g.add_argument("--where", metavar="EXPR",
                   help='filter rows, e.g. "fell", "not fell and speed_err_rms < 0.1", '
                        '"controller.k1 > 30" (at most 1000 characters; arithmetic in floats)')
    g.add_argument("--metric", default="speed_err_rms", help="ranking metric (lower is better)")
    g.add_argument("--limit", type=inputs.count(1), default=4,
                   help="at most this many walkers for --where alone (default 4)")
    s = v.add_argument_group("outputs")
    s.add_argument("--save", metavar="FILE.rrd", help="write a Rerun recording file")
    s.add_argument("--connect", nargs="?", const=DEFAULT_CONNECT, metavar="URL",
                   help=f"stream to a running viewer (default URL {DEFAULT_CONNECT})")
    s.add_argument("--serve", action="store_true",
                   help="serve over gRPC and host the web viewer; blocks until Ctrl-C")
    s.add_argument("--web-port", type=inputs.count(1, 65535), default=9090, help="web viewer port for --serve")
    s.add_argument("--grpc-port", type=inputs.count(1, 65535), default=9876, help="gRPC port for --serve")
    s.add_argument("--spawn", action="store_true",
                   help="spawn the native viewer (default when $DISPLAY is set and no other sink)")
    s.add_argument("--png", metavar="FILE.png", help="also render frames with MuJoCo into one PNG strip")
    s.add_argument("--png-every", type=inputs.count(1), default=10, help="render every N-th recorded frame")
    g.add_argument("--alone", action="store_true",
                   help="re-simulate the chosen walkers in a batch of their own, not in the sweep's "
                        "chunk layout (faster on a CPU for large chunks; the metrics then agree "
                        "with the stored rows to float32 rounding, ~1e-6, not bit for bit)")
    v.add_argument("--spacing", type=inputs.finite(0.0, 1000.0, lo_open=False), default=1.0, help="lateral distance between walkers, m")
    v.add_argument("--record-hz", type=inputs.finite(0.0, 1e6), default=60.0, help="trajectory capture rate, Hz (<= 60 logged)")
    v.set_defaults(func=cmd_view)


# --------------------------------------------------------------------------- sweep rows

def load_sweep(path: str) -> tuple[dict, list[dict]]:
    """A sweep directory's manifest and its finished rows, read through the sweep's store (a
    truncated, foreign or duplicate chunk is named on stderr and left out)."""
    from mjx_walk.sweep.store import NEEDS_VIEW, SweepError, SweepStore

    store = SweepStore(path)
    if not store.has_manifest():
        raise ViewError(f"{path} has no {store.manifest_path.name}: not a sweep directory (a sweep "
                        f"writes DIR/{store.manifest_path.name} and Parquet rows under DIR/chunks/); "
                        "pass a .toml config to view walkers of a config instead")
    skipped: list = []
    try:
        manifest, results = store.read(NEEDS_VIEW, skipped)
    except SweepError as e:  # (names the file and why, on its one line)
        raise ViewError(str(e)) from None
    for fn, why in skipped:
        print(f"mjx-walk view: skipped {fn}: {why}", file=sys.stderr)
    rows = results.rows()
    if not rows:
        raise ViewError(f"{path}: the Parquet files under {store.chunks}/ hold no rows")
    return manifest, rows


# --------------------------------------------------------------------------- simulation

def simulate(jobs, duration: float, record_hz: float = 60.0, log=print, reporter=None,
             batch: int | None = None, engine_=None):
    """Re-simulate ``jobs`` = ``[(walker_id, cfg, seed_offset), ...]`` with trajectory capture.

    Walkers whose configs share robot and physics settings share one batch (one engine). Returns
    ``[(walker_id, frames_of_one_walker, mj_model, metrics_row), ...]`` in the order of ``jobs``.
    ``reporter`` (:class:`mjx_walk.progress.Reporter`) draws the compile stage and the rollout bar.

    ``batch`` (a sweep's chunk size): run in a batch of exactly that many walkers (the chosen ones
    first, then copies of the last), the layout the sweep ran them in, so that their rows are
    reproduced bit for bit (a walker's row does not depend on its neighbours, but XLA's code for
    another batch size may round differently). ``engine_``: an Engine to use (tests).
    """
    from mjx_walk import cli, engine, viz
    from mjx_walk.progress import Reporter

    rep = reporter or Reporter(quiet=True)

    groups: dict = {}
    for j, (wid, cfg, off) in enumerate(jobs):
        groups.setdefault((cfg.robot, cfg.sim), []).append((j, wid, cfg, off))
    out: list = [None] * len(jobs)
    for members in groups.values():
        eng = engine_ if engine_ is not None else engine.Engine(members[0][2])
        plist = [eng.params_from_config(c, off) for _, _, c, off in members]
        layout = batch is not None and len(plist) <= batch
        if layout:
            plist += [plist[-1]] * (batch - len(plist))
        params = eng.stack(plist)
        t0 = time.perf_counter()
        bar = rep.rollout()
        try:
            res = eng.run(params, duration, record=len(members), record_hz=record_hz, progress=bar,
                          stage=rep.stage, pad=not layout)
        finally:
            bar.close()
        log(f"  simulated {len(members)} walker(s) x {duration:g} s in {time.perf_counter() - t0:.1f} s "
            f"(rollout {cli.compile_note(eng)}: {res.compile_s:.1f} s)")
        for r, (j, wid, _, _) in enumerate(members):
            out[j] = (wid, viz.walker_frames(res.frames, r), eng.mj_model, res.metrics.row(r))
    return out


def _jobs_from_config(a):
    from mjx_walk import config, configio

    sets = list(a.set)
    if a.walkers is not None:
        sets.append(f"scenario.walkers={a.walkers}")
    try:
        cfg = config.load(a.config, sets)
    except configio.ConfigError as e:
        raise ViewError(f"config error: {e}") from e
    n = cfg.scenario.walkers
    duration = a.duration if a.duration is not None else cfg.scenario.duration
    infos = {i: {"config": a.config, "seed": cfg.scenario.seed + i, **({"overrides": " ".join(a.set)} if a.set else {})}
             for i in range(n)}
    return [(i, cfg, i) for i in range(n)], duration, infos, {}, None


def _jobs_from_sweep(a):
    if a.walkers is not None:
        raise ViewError("--walkers is for the config form; choose sweep walkers with --walker/--best/--worst/--where")
    from mjx_walk.sweep.select import row_config, select_rows

    manifest, rows = load_sweep(a.config)
    chosen = select_rows(rows, walker=a.walker, best=a.best, worst=a.worst, where=a.where,
                         metric=a.metric, limit=a.limit)
    jobs, infos, expected = [], {}, {}
    for row in chosen:
        wid = int(row["walker"])
        jobs.append((wid, row_config(manifest, row, a.set), 0))
        infos[wid] = {k: v for k, v in row.items() if not isinstance(v, (list, dict))}
        if a.duration is None:
            expected[wid] = row  # same duration as the sweep: its metrics should be reproduced
    if a.duration is not None:
        duration = a.duration
    elif manifest.get("duration_s") is not None:
        duration = float(manifest["duration_s"])
    else:
        duration = float(manifest["base_config"].get("scenario", {}).get("duration", jobs[0][1].scenario.duration))
    batch = manifest.get("chunk_size")
    batch = None if a.alone or not isinstance(batch, int) or batch < 1 else batch
    return jobs, duration, infos, expected, batch


def compare_row(stored: dict, got: dict) -> list[tuple[str, object, object]]:
    """``(key, stored, now)`` for each metric of ``got`` that differs from the sweep's ``stored``
    row (NaN, an uncomputable metric, is stored as a null)."""
    def null(v):
        return v is None or (isinstance(v, float) and v != v)

    diffs = []
    for k, v in got.items():
        if k == "walker":
            continue
        now = None if null(v) else v
        if k not in stored or (stored[k] != now and not (null(stored[k]) and now is None)):
            diffs.append((k, None if null(stored.get(k)) else stored.get(k), now))
    return diffs


# --------------------------------------------------------------------------- sinks

def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def plan_sinks(a) -> dict:
    """Which outputs to use; raises ViewError when nothing can be shown."""
    spawn = a.spawn or (not (a.save or a.connect or a.serve or a.png) and _has_display())
    if a.spawn and not _has_display():
        print("mjx-walk view: warning: --spawn without $DISPLAY; the viewer may fail to open",
              file=sys.stderr)
    if not (spawn or a.save or a.connect or a.serve or a.png):
        raise ViewError("no display ($DISPLAY is not set), so the native viewer cannot be spawned: "
                        "pass --save FILE.rrd, --connect [URL] (a running viewer), --serve (web "
                        "viewer) or --png FILE.png")
    return {"spawn": spawn, "save": a.save, "connect": a.connect, "serve": a.serve}


def open_recording(sinks: dict, blueprint, a):
    """A RecordingStream attached to every requested sink (None when no Rerun sink is wanted)."""
    if not (sinks["spawn"] or sinks["save"] or sinks["connect"] or sinks["serve"]):
        return None, None
    import rerun as rr

    from mjx_walk import viz

    rec = viz.new_recording()
    server_uri = None
    if sinks["save"]:
        d = os.path.dirname(os.path.abspath(sinks["save"]))
        os.makedirs(d, exist_ok=True)
    if sinks["spawn"]:
        rec.spawn(connect=False)  # starts the viewer listening on 9876; connected below
    n = sum(bool(sinks[k]) for k in ("spawn", "save", "connect", "serve"))
    if n == 1 and sinks["save"]:
        rec.save(sinks["save"], default_blueprint=blueprint)
    elif n == 1 and sinks["connect"]:
        rec.connect_grpc(sinks["connect"], default_blueprint=blueprint)
    elif n == 1 and sinks["spawn"]:
        rec.connect_grpc(DEFAULT_CONNECT, default_blueprint=blueprint)
    elif n == 1 and sinks["serve"]:
        server_uri = rec.serve_grpc(grpc_port=a.grpc_port, default_blueprint=blueprint)
    else:
        out = []
        if sinks["save"]:
            out.append(rr.FileSink(sinks["save"]))
        grpc_urls = {u for u in (sinks["connect"], DEFAULT_CONNECT if sinks["spawn"] else None) if u}
        out += [rr.GrpcSink(u) for u in sorted(grpc_urls)]
        if sinks["serve"]:
            out.append(rr.GrpcServerSink(port=a.grpc_port))
            server_uri = f"rerun+http://127.0.0.1:{a.grpc_port}/proxy"
        rec.set_sinks(*out, default_blueprint=blueprint)
    return rec, server_uri


# --------------------------------------------------------------------------- command

def cmd_view(a) -> int:
    """Run ``mjx-walk view``."""
    try:
        return _view(a)
    except ViewError as e:
        print(f"mjx-walk view: {e}", file=sys.stderr)
        return 2


def _view(a) -> int:
    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    sinks = plan_sinks(a)
    for path, flag in ((a.save, "--save"), (a.png, "--png")):  # before the simulation, not after
        if path:
            try:
                inputs.check_file_target(path, flag, make_parent=True)
            except inputs.InputError as e:
                raise ViewError(str(e)) from None
    if a.png and not _has_display() and "mujoco" not in sys.modules:
        os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering (viz falls back to EGL anyway)
    if a.duration is not None and a.duration <= 0:
        raise ViewError("--duration must be > 0")
    if a.record_hz <= 0:
        raise ViewError("--record-hz must be > 0")
    sweep = os.path.isdir(a.config)
    if not sweep and (a.walker or a.best or a.worst or a.where):
        raise ViewError("--walker/--best/--worst/--where choose rows of a sweep directory, "
                        f"but {a.config} is not a directory")
    from mjx_walk.progress import Reporter

    rep = Reporter(quiet=getattr(a, "quiet", False))
    with rep.stage("starting (importing JAX and MuJoCo)"):
        from mjx_walk import engine  # noqa: F401
    jobs, duration, infos, expected, batch = (_jobs_from_sweep if sweep else _jobs_from_config)(a)
    ids = [w for w, _, _ in jobs]
    layout = f" in the sweep's chunk layout ({batch} walkers)" if batch and len(jobs) <= batch else ""
    log(f"mjx-walk view: {len(jobs)} walker(s) {ids} from {a.config}, {duration:g} s simulated{layout}")
    results = simulate(jobs, duration, a.record_hz, log=log, reporter=rep, batch=batch)

    from mjx_walk import cli, render, robot, viz

    rows = [r for _, _, _, r in results]
    for (wid, *_), r in zip(results, rows):
        r["walker"] = wid
    print(cli.format_table(rows, [c for c in cli.SUMMARY_COLS if c in rows[0]]))
    for wid, row in expected.items():
        got = next(r for r in rows if r["walker"] == wid)
        diffs = compare_row(row, got)
        if not diffs:
            log(f"  walker {wid}: the sweep's row reproduced exactly ({len(got) - 1} metrics)")
        else:
            shown = "; ".join(f"{k}: stored {s!r}, now {n!r}" for k, s, n in diffs[:4])
            more = f"; and {len(diffs) - 4} more" if len(diffs) > 4 else ""
            log(f"  note: walker {wid}: {len(diffs)} of {len(got) - 1} metrics differ from the "
                f"sweep's row ({shown}{more})")
        if wid in infos:
            infos[wid].update({f"resim.{k}": v for k, v in got.items() if k != "walker"})

    if a.png:
        wid, fr, m, _ = results[0]
        with rep.stage("rendering frames to PNG"):
            idx = render.render_frames(m, fr, a.png, every=a.png_every)
        log(f"  png: {a.png} (walker {wid}, {len(idx)} frames)")

    rec, server_uri = open_recording(sinks, viz.default_blueprint(ids, a.spacing) if any(
        sinks[k] for k in ("spawn", "save", "connect", "serve")) else None, a)
    if rec is None:
        return 0
    t0 = time.perf_counter()
    walkers = [(wid, fr) for wid, fr, _, _ in results]
    models = [m for _, _, m, _ in results]
    with rep.stage("logging to Rerun"):
        info = viz.log_run(rec, models, walkers, spacing=a.spacing, infos=infos,
                           joint_names=robot.joint_names())
        rec.flush()
    log(f"  logged {sum(i['pose_frames'] for i in info)} pose frames in {time.perf_counter() - t0:.1f} s")
    if sinks["save"]:
        log(f"  saved {sinks['save']}  (open with: rerun {sinks['save']})")
    if sinks["connect"] or sinks["spawn"]:
        log(f"  streamed to {sinks['connect'] or DEFAULT_CONNECT}")
    if sinks["serve"]:
        import rerun as rr

        rr.serve_web_viewer(web_port=a.web_port, open_browser=False, connect_to=server_uri)
        from urllib.parse import quote

        log(f"  web viewer: http://localhost:{a.web_port}/?url={quote(server_uri, safe='')}  "
            f"(gRPC {server_uri}); Ctrl-C to stop")
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            pass
    rec.disconnect()
    return 0
