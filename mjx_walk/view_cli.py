"""``mjx-walk view``: re-simulate chosen walkers with trajectory capture and stream them to Rerun.

Two forms::

    mjx-walk view CONFIG.toml [--duration S] [--walkers N] [--set k=v ...]
    mjx-walk view SWEEP_DIR (--walker ID ... | --best N | --worst N | --where EXPR) [--metric M]

Sinks (any combination): ``--save FILE.rrd``, ``--connect [URL]`` (a running viewer),
``--serve`` (gRPC server + web viewer, blocks until Ctrl-C), ``--spawn`` (native viewer; the
default when a display exists). ``--png FILE`` also writes a MuJoCo-rendered strip of frames.

Sweep directories (as ``mjx_walk.sweep`` writes them; see :func:`load_sweep`)::

    DIR/manifest.json   {"base_config": {...configio.to_dict(Config)...},   (required)
                         "axes": ["controller.k1", ...],    (swept dotted names)
                         "duration_s": 10.0, ...}           (simulated time)
    DIR/chunks/*.parquet  one row per walker: "walker" (int id, unique in the sweep),
                         "seed" (int, the walker's effective seed, i.e. WalkerParams.seed),
                         every swept value under its dotted name (non-scalar values as JSON
                         text), and metrics ("fell", "speed_err_rms", ...).

Each chosen walker's config is ``base_config`` + its swept values (``sweep.apply_values``, i.e.
``configio.replace_path`` plus the sweep's derived names such as ``scenario.target_speed``) +
``scenario.seed = seed``, simulated as walker offset 0 so that its PRNG seed is exactly ``seed``.
"""

from __future__ import annotations

import ast
import json
import math
import os
import sys
import time

from mjx_walk import inputs
from mjx_walk.errors import UserError

DEFAULT_CONNECT = "rerun+http://127.0.0.1:9876/proxy"
MANIFEST = "manifest.json"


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
    """Read ``DIR/manifest.json`` and every Parquet row under its chunks folder."""
    man_path = os.path.join(path, MANIFEST)
    if not os.path.isfile(man_path):
        raise ViewError(f"{path} has no {MANIFEST}: not a sweep directory (a sweep writes "
                        f"DIR/{MANIFEST} and Parquet rows under DIR/chunks/); pass a .toml "
                        "config to view walkers of a config instead")
    try:
        with open(man_path) as f:
            manifest = json.load(f)
    except json.JSONDecodeError as e:
        raise ViewError(f"{man_path}: invalid JSON: {e}") from e
    if not isinstance(manifest, dict) or not isinstance(manifest.get("base_config"), dict):
        raise ViewError(f"{man_path}: missing 'base_config' (the sweep's base config as a table)")
    sub = "chunks"  # where sweep.run_sweep writes them (the manifest's "chunks" is a count)
    from mjx_walk import sweep

    skipped: list = []
    try:  # report's reader: a truncated, foreign or duplicate chunk is named and left out
        rows = sweep.read_rows(path, skipped, chunks_dir=sub).to_pylist()
    except sweep.SweepError as e:  # (names every file and why, on its one line)
        raise ViewError(str(e)) from None
    for fn, why in skipped:
        print(f"mjx-walk view: skipped {fn}: {why}", file=sys.stderr)
    if not rows:
        raise ViewError(f"{path}: the Parquet files under {os.path.join(path, sub)}/ hold no rows")
    if "walker" not in rows[0]:
        raise ViewError(f"{path}: rows have no 'walker' column")
    return manifest, rows


_ALLOWED = (ast.Expression, ast.BoolOp, ast.And, ast.Or, ast.UnaryOp, ast.Not, ast.USub, ast.UAdd,
            ast.Compare, ast.Eq, ast.NotEq, ast.Lt, ast.LtE, ast.Gt, ast.GtE, ast.In, ast.NotIn,
            ast.BinOp, ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Mod, ast.Pow, ast.Name, ast.Load,
            ast.Constant, ast.Call, ast.Tuple, ast.List, ast.IfExp)
_FUNCS = {"abs": abs, "min": min, "max": max, "isnan": lambda x: x is None or x != x}
WHERE_MAX_CHARS = 1000  # the --where language is bounded: its size ...
WHERE_MAX_NODES = 300


def _number(x) -> float:
    """An arithmetic operand as a float (so that no operation can grow without bound)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise TypeError(f"not a number: {x!r}")  # a missing metric (None) or a string
    try:
        return float(x)
    except OverflowError:  # an int literal beyond float's range
        return math.inf if x > 0 else -math.inf


def _arith(op):
    """... and its arithmetic is float arithmetic: 10**10**10 is inf at once, not a hang; 1/0 is inf."""
    def f(a, b):
        a, b = _number(a), _number(b)
        try:
            r = op(a, b)
        except ZeroDivisionError:
            return math.nan if a == 0 or a != a else math.copysign(math.inf, a)
        except OverflowError:
            return math.inf
        return math.nan if isinstance(r, complex) else r
    return f


_OPS = {ast.Add: ("_add", _arith(lambda a, b: a + b)), ast.Sub: ("_sub", _arith(lambda a, b: a - b)),
        ast.Mult: ("_mul", _arith(lambda a, b: a * b)), ast.Div: ("_div", _arith(lambda a, b: a / b)),
        ast.Mod: ("_mod", _arith(lambda a, b: a % b)), ast.Pow: ("_pow", _arith(lambda a, b: a ** b))}
_OP_FUNCS = dict(_OPS.values())


class _FloatOps(ast.NodeTransformer):
    """a OP b -> _op(a, b) (float arithmetic), -a -> _sub(0, a)."""

    def visit_BinOp(self, node):
        self.generic_visit(node)
        if type(node.op) not in _OPS:
            return node  # refused by the whitelist
        name = _OPS[type(node.op)][0]
        return ast.copy_location(ast.Call(func=ast.Name(id=name, ctx=ast.Load()),
                                          args=[node.left, node.right], keywords=[]), node)


def _short(expr: str) -> str:
    return expr if len(expr) <= 80 else expr[:77] + "..."


def compile_where(expr: str, columns) -> callable:
    """A row predicate from a Python-like expression over column names (dotted names allowed).

    Bounded: at most ``WHERE_MAX_CHARS`` characters and ``WHERE_MAX_NODES`` syntax nodes, and
    arithmetic in floats, so no expression can take long or use much memory on any row.
    """
    columns = set(columns)
    if len(expr) > WHERE_MAX_CHARS:
        raise ViewError(f"--where: the expression has {len(expr)} characters; at most {WHERE_MAX_CHARS}")
    try:
        tree = ast.parse(expr, mode="eval")
    except SyntaxError as e:
        raise ViewError(f"--where {_short(expr)!r}: {e.msg}") from e
    except (MemoryError, RecursionError, ValueError):
        raise ViewError(f"--where {_short(expr)!r}: too deeply nested") from None
    n_nodes = sum(1 for _ in ast.walk(tree))
    if n_nodes > WHERE_MAX_NODES:
        raise ViewError(f"--where: the expression has {n_nodes} syntax nodes; at most {WHERE_MAX_NODES}")
    mangled = {}

    class Dotted(ast.NodeTransformer):
        def visit_Attribute(self, node):
            parts = []
            n = node
            while isinstance(n, ast.Attribute):
                parts.append(n.attr)
                n = n.value
            if not isinstance(n, ast.Name):
                raise ViewError(f"--where {_short(expr)!r}: unsupported expression")
            name = ".".join([n.id, *reversed(parts)])
            key = mangled.setdefault(name, f"_c{len(mangled)}")
            return ast.copy_location(ast.Name(id=key, ctx=ast.Load()), node)

        def visit_Name(self, node):
            if node.id in _FUNCS or node.id in ("True", "False", "None"):
                return node
            key = mangled.setdefault(node.id, f"_c{len(mangled)}")
            return ast.copy_location(ast.Name(id=key, ctx=ast.Load()), node)

    tree = ast.fix_missing_locations(Dotted().visit(tree))
    for node in ast.walk(tree):
        if not isinstance(node, _ALLOWED):
            raise ViewError(f"--where {_short(expr)!r}: {type(node).__name__} is not allowed")
        if isinstance(node, ast.Call) and not (isinstance(node.func, ast.Name) and node.func.id in _FUNCS):
            raise ViewError(f"--where {_short(expr)!r}: only {', '.join(_FUNCS)} may be called")
    tree = ast.fix_missing_locations(_FloatOps().visit(tree))
    unknown = sorted(n for n in mangled if n not in columns)
    if unknown:
        raise ViewError(f"--where {_short(expr)!r}: unknown column(s) {', '.join(unknown)}; columns: "
                        + ", ".join(sorted(columns)))
    code = compile(tree, "<where>", "eval")

    def pred(row):
        ns = {**_FUNCS, **_OP_FUNCS}
        ns.update({key: row.get(name) for name, key in mangled.items()})
        try:
            return bool(eval(code, {"__builtins__": {}}, ns))  # noqa: S307 (names/ops whitelisted)
        except (TypeError, ValueError, ArithmeticError):  # e.g. None < 0.1 for a missing metric
            return False

    return pred


def _metric_key(row, metric):
    v = row.get(metric)
    bad = v is None or (isinstance(v, float) and math.isnan(v))
    return (bool(row.get("fell", False)), math.inf if bad else float(v))


def select_rows(rows: list[dict], *, walker=(), best=None, worst=None, where=None,
                metric="speed_err_rms", limit=4) -> list[dict]:
    """Choose rows: ``where`` filters first; then ``walker`` ids, or ``best``/``worst`` by ``metric``."""
    if not (walker or best or worst or where):
        raise ViewError("choose walkers of the sweep with --walker ID, --best N, --worst N or --where EXPR")
    pool = rows
    if where:
        pred = compile_where(where, set().union(*(r.keys() for r in rows)))
        pool = [r for r in rows if pred(r)]
        if not pool:
            raise ViewError(f"--where {where!r} matches none of the {len(rows)} rows")
    chosen: list[dict] = []
    if walker:
        by_id = {int(r["walker"]): r for r in pool}
        missing = [w for w in walker if w not in by_id]
        if missing:
            raise ViewError(f"no walker(s) {', '.join(map(str, missing))} in the sweep"
                            + (" (after --where)" if where else "")
                            + f"; ids range {min(by_id, default='-')}..{max(by_id, default='-')}")
        chosen += [by_id[w] for w in walker]
    if best or worst:
        if metric not in set().union(*(r.keys() for r in pool)):
            raise ViewError(f"--metric {metric!r} is not a column of the sweep's rows")
        ranked = sorted(pool, key=lambda r: _metric_key(r, metric))
        if best:
            chosen += ranked[:best]
        if worst:
            chosen += ranked[::-1][:worst]
    if not chosen:  # --where alone
        chosen = pool[:limit]
    seen, out = set(), []
    for r in chosen:
        if int(r["walker"]) not in seen:
            seen.add(int(r["walker"]))
            out.append(r)
    return out


def swept_names(manifest: dict, row: dict) -> list[str]:
    """Dotted names of a row's swept values: the manifest's "axes", else config leaves."""
    from mjx_walk import configio
    from mjx_walk.config import Config

    names = manifest.get("axes")
    if names:
        return [n if isinstance(n, str) else n["name"] for n in names]
    leaves = set(configio.field_names(Config))
    return [k for k in row if k in leaves and k != "scenario.seed"]


def _decode(cfg, name: str, value):
    """A stored axis value as the config takes it (non-scalar values are stored as JSON text)."""
    from mjx_walk import configio

    if not isinstance(value, str):
        return value
    try:
        if isinstance(configio.get_path(cfg, name), str):
            return value
    except configio.ConfigError:
        pass
    try:
        return json.loads(value)
    except ValueError:
        return value


def row_config(manifest: dict, row: dict, sets=()):
    """One sweep row's config: base_config + swept values + scenario.seed = row seed (+ --set)."""
    from mjx_walk import configio
    from mjx_walk.config import Config
    from mjx_walk.sweep import apply_values

    try:
        cfg = configio.from_dict(Config, manifest["base_config"])
        values = {}
        for name in swept_names(manifest, row):
            if name not in row:
                raise ViewError(f"walker {row.get('walker')}: row has no column {name!r} (a swept name)")
            values[name] = _decode(cfg, name, row[name])
        cfg = apply_values(cfg, values)  # knows the sweep's derived names
        if row.get("seed") is not None:
            cfg = configio.replace_path(cfg, "scenario.seed", int(row["seed"]))
        if sets:
            cfg = configio.from_dict(Config, configio.apply_overrides(configio.to_dict(cfg), sets, Config))
    except (configio.ConfigError, ValueError, TypeError) as e:
        if isinstance(e, ViewError):
            raise
        raise ViewError(f"walker {row.get('walker')}: config error: {e}") from e
    return cfg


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

    engine.enable_compilation_cache()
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
            out[j] = (wid, viz.walker_frames(res.frames, r), eng.mj_model, res.rows[r])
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
    diffs = []
    for k, v in got.items():
        if k == "walker":
            continue
        now = None if isinstance(v, float) and v != v else v
        if k not in stored or stored[k] != now:
            diffs.append((k, stored.get(k), now))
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

    from mjx_walk import cli, robot, viz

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
            idx = viz.render_frames(m, fr, a.png, every=a.png_every)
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
