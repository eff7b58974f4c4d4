"""``mjx-walk bench``: throughput of the whole walker (controller + physics) and of physics alone.

Measures, after a warm-up and over several repeats (median): walker-steps per second of the
whole walker and of physics alone for the same model, the stock MJX humanoid's physics rate for
reference, compile time (cold, and warm through the persistent cache in a fresh process), peak
device memory per walker, and with ``--cpu-peer`` the same model stepped by ``mujoco.batch`` on
every CPU core (physics only, joint PD torques computed in numpy). An edge module.
"""

from __future__ import annotations

import contextlib
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

from mjx_walk import inputs


def _versions() -> dict:
    from mjx_walk.provenance import versions

    v = versions()  # the one source of versions
    return {"mujoco": v["mujoco"], "mujoco-mjx": v["mjx"] or "?", "jax": v["jax"], "python": v["python"]}


def _device() -> str:
    import jax

    d = jax.devices()[0]
    return getattr(d, "device_kind", d.platform)


def _peak_bytes() -> int | None:
    import jax

    try:
        st = jax.devices()[0].memory_stats()
        return int(st.get("peak_bytes_in_use", 0)) if st else None
    except Exception:
        return None


def _median_rate(fn, arg, steps_per_call: int, walkers: int, repeats: int):
    """Run ``fn`` repeatedly (output fed back), return median walker-steps/s and per-call times."""
    import jax

    times = []
    x = arg
    for _ in range(repeats):
        t0 = time.perf_counter()
        x = fn(*x) if isinstance(x, tuple) else fn(x)
        jax.block_until_ready(x)
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    return walkers * steps_per_call / med, times


# MuJoCo Warp's buffers for the stock humanoid (sim.impl = "warp"): it falls and lies on the
# floor under the trivial law, touching it with many capsules
STOCK_WARP_CONTACTS = 48
STOCK_WARP_NJMAX = 256


def physics_only_fn(mj_model, steps: int, standing_q=None, unroll: int = 1, precision: str = "highest",
                    cpu_cholesky: str = "auto", impl: str = "jax", warp_contacts: int | None = None,
                    warp_njmax: int | None = None):
    """jit(scan(vmap(mjx.step))) with a joint PD law to a fixed posture (the trivial law).

    ``impl="warp"``: MuJoCo Warp behind MJX, with ``warp_contacts`` contacts a world (its one
    contact buffer is sized for the batch) and ``warp_njmax`` constraint rows a world
    (default: the engine's, for the walker's model)."""
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    from mjx_walk import xla_cpu

    from mjx_walk import engine as engine_mod

    xla_cpu.use_cpu_cholesky(cpu_cholesky)  # as the engine does (sim.cpu_cholesky; CPU only)
    if impl == "warp":
        engine_mod.require_warp()
        warp_contacts = warp_contacts or engine_mod.WARP_CONTACTS_PER_WALKER
        warp_njmax = warp_njmax or engine_mod.WARP_NJMAX
    mx = engine_mod.put_model(mj_model, impl)
    nu = mj_model.nu
    qadr = np.array([mj_model.jnt_qposadr[mj_model.actuator_trnid[i, 0]] for i in range(nu)])
    dadr = np.array([mj_model.jnt_dofadr[mj_model.actuator_trnid[i, 0]] for i in range(nu)])
    q0 = jnp.asarray(standing_q[qadr] if standing_q is not None else np.zeros(nu), jnp.float32)
    gear = jnp.asarray(mj_model.actuator_gear[:, 0], jnp.float32)

    def step(d):
        u = (100.0 * (q0 - d.qpos[qadr]) - 5.0 * d.qvel[dadr]) / gear
        return mjx.step(mx, d.replace(ctrl=u))

    def rollout(d):
        with jax.default_matmul_precision(precision):  # as the engine does (sim.matmul_precision)
            return jax.lax.scan(lambda d, _: (jax.vmap(step)(d), None), d, None, length=steps, unroll=unroll)[0]

    def init(n):
        if impl == "warp":  # as MJX's Warp speed test: make_data vmapped (contact buffer unbatched)
            def one(_):
                d0 = mjx.make_data(mj_model, impl="warp", naconmax=warp_contacts * n, njmax=warp_njmax)
                return d0 if standing_q is None else d0.replace(qpos=jnp.asarray(standing_q, jnp.float32))
            return jax.jit(jax.vmap(one))(jnp.arange(n))
        d0 = mjx.make_data(mx, impl="jax")
        if standing_q is not None:
            d0 = d0.replace(qpos=jnp.asarray(standing_q, jnp.float32))
        return jax.tree.map(lambda x: jnp.broadcast_to(x, (n,) + x.shape).copy(), d0)

    return jax.jit(rollout, donate_argnums=0), init


_REPORTER = None  # the CLI's progress.Reporter (compile stages), set by cmd_bench

CPU_WALKERS = "4,16,32"  # default batch sizes on a CPU
GPU_WALKERS = "1024,4096,16384,32768,65536"  # ... on a GPU


def _aot(fn, *args, note=None, label=""):
    """Lower and compile ``fn`` for ``args`` ahead of time: the executable, timings and XLA bytes.

    Tracing/lowering and XLA compilation are timed apart (on the GPU the compile includes XLA's
    autotuning), and the executable's own buffer sizes give the device memory the program needs
    (arguments + outputs - donated aliases + temporaries), independent of what ran before it.
    """
    note = note or (lambda msg: None)
    t0 = time.perf_counter()
    lowered = fn.lower(*args)
    t1 = time.perf_counter()
    note(f"{label}: traced and lowered in {t1 - t0:.1f} s; compiling")
    with (_REPORTER.stage(f"{label}: compiling") if _REPORTER is not None else contextlib.nullcontext()):
        compiled = lowered.compile()
    t2 = time.perf_counter()
    nbytes = None
    try:
        ma = compiled.memory_analysis()
        nbytes = int(ma.argument_size_in_bytes + ma.output_size_in_bytes - ma.alias_size_in_bytes
                     + ma.temp_size_in_bytes)
    except Exception:  # not every backend reports it
        pass
    note(f"{label}: compiled in {t2 - t1:.1f} s"
         + (f", program needs {nbytes / 2**20:.0f} MiB" if nbytes is not None else ""))
    return compiled, {"lower_s": t1 - t0, "xla_compile_s": t2 - t1, "program_bytes": nbytes}


def bench_physics(mj_model, walkers: int, steps: int, repeats: int, standing_q=None,
                  unroll: int = 1, note=None, precision: str = "highest", cpu_cholesky: str = "auto",
                  impl: str = "jax", warp_contacts: int | None = None, warp_njmax: int | None = None) -> dict:
    """Physics-only rate for one model at one batch size."""
    import jax

    fn, init = physics_only_fn(mj_model, steps, standing_q, unroll, precision, cpu_cholesky, impl,
                               warp_contacts, warp_njmax)
    d = init(walkers)
    t0 = time.perf_counter()
    fn_c, info = _aot(fn, d, note=note, label=f"physics {walkers}")
    d = fn_c(d)
    jax.block_until_ready(d)
    compile_s = time.perf_counter() - t0  # lower + compile + first call, as a user waits for it
    first_call_s = compile_s - info["lower_s"] - info["xla_compile_s"]
    rate, times = _median_rate(fn_c, d, steps, walkers, repeats)
    return {"rate": rate, "compile_s": compile_s, "first_call_s": first_call_s, "times": times, **info}


def bench_walker(cfg, walkers: int, steps: int, repeats: int, note=None, devices=None) -> dict:
    """Whole-walker rate (controller + physics), through the engine's jitted segment.

    ``devices`` > 1: the batch's walker axis is sharded over that many local devices (the batch
    must be a multiple of it; ``cmd_bench`` checks), as ``Engine(devices=N)`` runs it."""
    import jax

    from mjx_walk import engine as engine_mod

    eng = engine_mod.Engine(cfg, devices=devices)
    params = eng.shard(eng.batch_params(cfg, walkers))
    ws = eng.init(params)
    chunks = max(1, steps // engine_mod.CHUNK_TICKS)
    steps = chunks * engine_mod.CHUNK_TICKS  # ticks per timed call: whole chunks of the engine's loop
    fn = eng.segment_fn(steps, 0)
    args = eng.replicate((jax.numpy.int32(chunks), jax.numpy.int32(2**30), jax.numpy.int32(1)))  # every tick counted
    t0 = time.perf_counter()
    fn_c, info = _aot(fn, params, ws, *args, note=note, label=f"walker {walkers}")
    ws, _ = fn_c(params, ws, *args)
    jax.block_until_ready(ws.tick)
    compile_s = time.perf_counter() - t0
    first_call_s = compile_s - info["lower_s"] - info["xla_compile_s"]
    peak = _peak_bytes()
    times = []
    for _ in range(repeats):
        t1 = time.perf_counter()
        ws, _ = fn_c(params, ws, *args)
        jax.block_until_ready(ws.tick)
        times.append(time.perf_counter() - t1)
    med = statistics.median(times)
    return {"rate": walkers * steps * eng.substeps / med, "tick_rate": walkers * steps / med, "devices": eng.devices,
            "compile_s": compile_s, "first_call_s": first_call_s, "times": times, "peak_bytes": peak,
            "fell": float(np.mean(np.asarray(ws.acc.fell))), **info}


def bench_cpu_peer(mj_model, walkers: int, steps: int, repeats: int, standing_q=None) -> dict:
    """The same model stepped by ``mujoco.batch`` on every CPU core (physics only)."""
    import mujoco
    from mujoco import batch as mjbatch

    nthread = os.cpu_count() or 1
    b = mjbatch.Batch(mj_model, nsim=walkers, nthread=nthread)
    nu = mj_model.nu
    qadr = np.array([mj_model.jnt_qposadr[mj_model.actuator_trnid[i, 0]] for i in range(nu)])
    dadr = np.array([mj_model.jnt_dofadr[mj_model.actuator_trnid[i, 0]] for i in range(nu)])
    qpos, qvel, ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
    if standing_q is not None:
        qpos[:] = standing_q
    q0 = standing_q[qadr] if standing_q is not None else np.zeros(nu)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            ctrl[:] = 100.0 * (q0 - qpos[:, qadr]) - 5.0 * qvel[:, dadr]
            b.step()
        times.append(time.perf_counter() - t0)
    del mujoco
    return {"rate": walkers * steps / statistics.median(times), "nthread": nthread, "times": times}


def stock_humanoid_model():
    """The stock MJX humanoid (27 DoF) shipped with mujoco-mjx's test data, 5 ms, 1 Newton iteration."""
    import mujoco
    from mujoco import mjx

    path = os.path.join(os.path.dirname(mjx.__file__), "test_data", "humanoid", "humanoid.xml")
    m = mujoco.MjModel.from_xml_path(path)
    m.opt.timestep = 0.005
    m.opt.iterations = 1
    return m


def warm_start_seconds(config_path: str | None, sets: list[str], walkers: int,
                       exec_cache: bool = True, cache_dir: str | None = None) -> dict:
    """A fresh process's time to its first completed control tick, s, and where it went.

    Keys: ``total_s`` and its parts ``import_s`` (python, jax, mujoco, this package), ``engine_s``
    (model build, backend start, ``put_model``), ``params_s``, ``load_or_compile_s`` (init and
    segment programs: traced + lowered + cache read, or loaded whole), ``first_tick_s``; and
    ``exec_cache`` (hit/miss per program) and ``qpos_sha256`` (of the state after that tick).
    ``exec_cache=False`` turns off the stored executables (``mjx_walk.aot``), leaving only JAX's
    persistent compilation cache; ``cache_dir`` replaces the user's cache (``MJX_WALK_CACHE``).
    """
    code = ("import time,sys,json; t0=time.perf_counter(); import logging; logging.disable(logging.WARNING);"
            "from mjx_walk import cli, config, engine; import jax; t1=time.perf_counter();"
            "cli.xla_gpu_defaults(); engine.enable_compilation_cache();"
            f"cfg=config.load({config_path!r}, {sets!r}); e=engine.Engine(cfg); t2=time.perf_counter();"
            f"p=e.batch_params(cfg,{walkers}); jax.block_until_ready(p); t3=time.perf_counter();"
            "r=e.run(p, e.ctrl_dt); t4=time.perf_counter(); import hashlib, numpy as np;"
            "print(json.dumps({'total_s': t4-t0, 'import_s': t1-t0, 'engine_s': t2-t1, 'params_s': t3-t2,"
            "'load_or_compile_s': r.compile_s, 'first_tick_s': r.wall_s-r.compile_s, 'exec_cache': e.exec_cache,"
            "'qpos_sha256': hashlib.sha256(np.asarray(r.state.data.qpos).tobytes()).hexdigest()}))")
    env = dict(os.environ, MJX_WALK_EXEC_CACHE="1" if exec_cache else "0")
    if cache_dir:
        env["MJX_WALK_CACHE"] = cache_dir
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900,
                         env=env)
    if out.returncode != 0:
        raise RuntimeError(f"fresh process exited with {out.returncode}: {out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def run_bench(cfg, config_path, sets, walkers_list, steps: int, repeats: int, physics_only=False,
              cpu_peer=False, stock=True, warm=True, devices=None) -> list[dict]:
    """All measurements for each batch size; one row per batch size."""
    from mjx_walk import robot

    rows = []
    impl = cfg.sim.impl  # physics alone and the stock model on the walker's backend
    model = robot.build_model(cfg.robot, cfg.sim.physics())
    q_stand = robot.standing_qpos(cfg.robot)
    stock_m = stock_humanoid_model() if stock else None
    t_start = time.perf_counter()

    def note(msg):  # progress on stderr, so that a run cut off by a time limit shows where it was
        print(f"[bench {time.perf_counter() - t_start:7.1f} s] {msg}", file=sys.stderr, flush=True)

    for n in walkers_list:
        row = {"walkers": n, "impl": impl, "steps": steps, "repeats": repeats, "dt_ms": cfg.sim.timestep * 1e3,
               "iterations": cfg.sim.iterations, "ls_iterations": cfg.sim.ls_iterations,
               "matmul_precision": cfg.sim.matmul_precision, "devices": devices or 1}
        prec = cfg.sim.matmul_precision
        ph = bench_physics(model, n, steps * cfg.sim.substeps, repeats, q_stand, cfg.sim.scan_unroll, note,
                           prec, cfg.sim.cpu_cholesky, impl)
        row.update(physics_rate=ph["rate"], physics_compile_s=ph["compile_s"],
                   physics_xla_compile_s=ph["xla_compile_s"],
                   physics_program_bytes_per_walker=(ph["program_bytes"] / n) if ph["program_bytes"] else None)
        note(f"{n} walkers: physics {ph['rate'] / 1e6:.3f} M steps/s (compile {ph['compile_s']:.1f} s)")
        if not physics_only:
            wk = bench_walker(cfg, n, steps, repeats, note, devices=devices)
            row.update(walker_rate=wk["rate"], walker_compile_s=wk["compile_s"],
                       walker_xla_compile_s=wk["xla_compile_s"],
                       program_bytes_per_walker=(wk["program_bytes"] / n) if wk["program_bytes"] else None,
                       ratio_walker_physics=wk["rate"] / ph["rate"],
                       peak_bytes_per_walker=(wk["peak_bytes"] / n) if wk["peak_bytes"] else None,
                       fell_fraction=wk["fell"])
            note(f"{n} walkers: walker {wk['rate'] / 1e6:.3f} M steps/s (compile {wk['compile_s']:.1f} s)")
        if stock_m is not None:
            st = bench_physics(stock_m, n, steps, repeats, stock_m.qpos0.copy(), note=note, precision=prec,
                               cpu_cholesky=cfg.sim.cpu_cholesky, impl=impl, warp_contacts=STOCK_WARP_CONTACTS,
                               warp_njmax=STOCK_WARP_NJMAX)
            row.update(stock_physics_rate=st["rate"])
            note(f"{n} walkers: stock humanoid {st['rate'] / 1e6:.3f} M steps/s")
        if cpu_peer:
            # as many steps a timed call as the GPU rows (a rate: batches past 4096 add no threads)
            cp = bench_cpu_peer(model, min(n, 4096), steps * cfg.sim.substeps, repeats, q_stand)
            row.update(cpu_peer_rate=cp["rate"], cpu_threads=cp["nthread"])
            if "walker_rate" in row:
                row["ratio_walker_cpu"] = row["walker_rate"] / cp["rate"]
        rows.append(row)
        print(json.dumps({k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items()}),
              file=sys.stderr, flush=True)
    if warm:
        # Four fresh processes, each the same first tick: JAX's cache alone (filled, then read),
        # then the stored executables (stored from a fresh compile with JAX's cache skipped, then
        # loaded). A failed process is reported, and the rows measured above are kept.
        n0 = walkers_list[0]
        runs = {}
        for name, ex in (("first", False), ("jax_cache", False), ("exec_store", True), ("exec_cache", True)):
            try:
                runs[name] = warm_start_seconds(config_path, list(sets), n0, exec_cache=ex)
            except (RuntimeError, subprocess.TimeoutExpired, ValueError) as e:
                runs[name] = {"error": str(e)[-500:] or type(e).__name__}
            v = runs[name]
            note(f"fresh process, {name}: " + ", ".join(
                f"{p} {x:.1f} s" if isinstance(x, float) else f"{p} {x}" for p, x in v.items()
                if p != "qpos_sha256"))
        rows[0]["warm_start_parts"] = runs
        for key, name in (("first_process_first_step_s", "first"),
                          ("warm_first_step_jax_cache_s", "jax_cache"), ("warm_first_step_s", "exec_cache")):
            if "total_s" in runs[name]:
                rows[0][key] = runs[name]["total_s"]
        digests = {v["qpos_sha256"] for v in runs.values() if "qpos_sha256" in v}
        rows[0]["warm_same_state"] = len(digests) == 1
    return rows


def format_rows(rows: list[dict]) -> str:
    """Plain table of the measurements (M steps/s)."""
    cols = [("walkers", "walkers", "{:d}"), ("impl", "impl", "{}"), ("physics_rate", "physics M/s", "{:.3f}"),
            ("walker_rate", "walker M/s", "{:.3f}"), ("ratio_walker_physics", "walker/phys", "{:.2f}"),
            ("stock_physics_rate", "stock M/s", "{:.3f}"), ("cpu_peer_rate", "cpu M/s", "{:.3f}"),
            ("ratio_walker_cpu", "walker/cpu", "{:.1f}"), ("walker_compile_s", "jit s", "{:.1f}"),
            ("program_bytes_per_walker", "B/walker", "{:.0f}")]
    from mjx_walk.tables import format_table

    return format_table(rows, [(k, h, (lambda v, f=f, k=k: f.format(v / 1e6 if k.endswith("rate") else v)))
                               for k, h, f in cols], min_width=12, rule=False)


def markdown_rows(rows: list[dict], cmd: str) -> str:
    """Markdown table rows for docs/benchmarks.md."""
    v = _versions()
    dev = _device()
    lines = []
    for r in rows:
        def g(k, scale=1.0, f="{:.3f}"):
            x = r.get(k)
            return "-" if x is None else f.format(x / scale)
        lines.append(
            f"| {time.strftime('%Y-%m-%d')} | {dev} | mujoco {v['mujoco']}, mjx {v['mujoco-mjx']}, jax {v['jax']} "
            f"| {r['walkers']} | {r['dt_ms']:g} ms, newton {r['iterations']}/{r['ls_iterations']}"
            f"{', Warp' if r.get('impl') == 'warp' else ''} "
            f"| {g('physics_rate', 1e6)} | {g('walker_rate', 1e6)} | {g('ratio_walker_physics', f='{:.2f}')} "
            f"| {g('stock_physics_rate', 1e6)} | {g('cpu_peer_rate', 1e6)} | {g('walker_compile_s', f='{:.1f}')} "
            f"| {g('warm_first_step_s', f='{:.1f}')} | {g('program_bytes_per_walker', f='{:.0f}')} | `{cmd}` |")
    return "\n".join(lines)


def insert_rows(text: str, rows_md: str) -> str:
    """Put Markdown rows at the end of the results table (the one headed ``| date | card``)."""
    lines = text.splitlines(keepends=True)
    head = next((i for i, ln in enumerate(lines) if ln.startswith("| date | card |")), None)
    if head is None:
        return text + ("" if text.endswith("\n") or not text else "\n") + rows_md + "\n"
    end = head + 1
    while end < len(lines) and lines[end].startswith("|"):
        end += 1
    return "".join(lines[:end]) + rows_md + "\n" + "".join(lines[end:])


def cmd_bench(a) -> int:
    """Entry of ``mjx-walk bench``."""
    global _REPORTER
    from mjx_walk import cli
    from mjx_walk.progress import Reporter

    _REPORTER = Reporter(quiet=getattr(a, "quiet", False))
    if a.walkers is None:
        import jax

        a.walkers = CPU_WALKERS if jax.default_backend() == "cpu" else GPU_WALKERS
        print(f"mjx-walk bench: batch sizes {a.walkers} (the {jax.default_backend().upper()} default; "
              f"--walkers to choose)", file=sys.stderr)
    try:
        walkers = [int(x) for x in a.walkers.split(",") if x.strip()]
    except ValueError:
        raise cli.UsageError(f"--walkers must be a comma-separated list of integers, got {a.walkers!r}")
    from mjx_walk import inputs
    from mjx_walk.config import MAX_WALKERS

    if not walkers or min(walkers) < 1:
        raise cli.UsageError("--walkers needs at least one batch size >= 1")
    if max(walkers) > MAX_WALKERS:
        raise cli.UsageError(f"--walkers: each batch size must be <= {MAX_WALKERS} (one batch, "
                             f"as scenario.walkers), got {max(walkers)}")
    if len(walkers) > MAX_BATCH_SIZES:
        raise cli.UsageError(f"--walkers: at most {MAX_BATCH_SIZES} batch sizes, got {len(walkers)}")
    if a.steps < 1 or a.repeats < 1:
        raise cli.UsageError("--steps and --repeats must be >= 1")
    if a.steps > MAX_STEPS or a.repeats > MAX_REPEATS:
        raise cli.UsageError(f"--steps must be <= {MAX_STEPS} and --repeats <= {MAX_REPEATS}, "
                             f"got {a.steps} and {a.repeats}")
    for path, flag in ((a.json, "--json"), (a.append, "--append")):  # before measuring, not after
        if path:
            try:
                inputs.check_file_target(path, flag)
            except inputs.InputError as e:
                raise cli.UsageError(str(e)) from None
    cfg = cli._load_config(a.config, a.set)
    devices = None
    if a.devices is not None:  # the whole walker only: physics-only and the stock model stay on one device
        from mjx_walk import engine as engine_mod

        try:
            devices = engine_mod.resolve_devices(a.devices)
        except engine_mod.DeviceError as e:
            raise cli.UsageError(str(e)) from None
        bad = [n for n in walkers if n % devices]
        if bad:
            raise cli.UsageError(f"--walkers: with --devices {devices} each batch size must be a "
                                 f"multiple of {devices}, got {bad[0]}")
    # No persistent cache in this process: "JIT s (cold)" must not read an earlier run's entries.
    # The warm-start processes use the cache.
    rows = run_bench(cfg, a.config, a.set, walkers, a.steps, a.repeats, physics_only=a.physics_only,
                     cpu_peer=a.cpu_peer, stock=not a.no_stock, warm=not a.no_warm, devices=devices)
    print(f"device: {_device()}  versions: {_versions()}")
    print(format_rows(rows))
    if all(k in rows[0] for k in ("first_process_first_step_s", "warm_first_step_jax_cache_s",
                                   "warm_first_step_s")):
        print(f"first control tick of a fresh process ({rows[0]['walkers']} walkers): "
              f"{rows[0]['first_process_first_step_s']:.1f} s; then "
              f"{rows[0]['warm_first_step_jax_cache_s']:.1f} s with JAX's compilation cache alone and "
              f"{rows[0]['warm_first_step_s']:.1f} s with the stored executables too (mjx_walk.aot)")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"device": _device(), "versions": _versions(), "rows": rows}, f, indent=1)
    if a.append:
        cmd = "mjx-walk bench " + " ".join(sys.argv[2:])
        old = open(a.append).read() if os.path.exists(a.append) else ""
        from mjx_walk.atomic import write_text_atomic

        write_text_atomic(a.append, insert_rows(old, markdown_rows(rows, cmd)))  # never half-written
        print(f"appended {len(rows)} row(s) to {a.append}")
    return 0


MAX_BATCH_SIZES = 32  # --walkers entries (each one compiles two programs)
MAX_STEPS = 10 ** 6  # --steps: control ticks per timed call
MAX_REPEATS = 1000


def register(sub) -> None:
    """Add the ``bench`` subcommand."""
    b = sub.add_parser("bench", help="measure walker-steps/s of the whole walker and of physics alone")
    b.add_argument("config", nargs="?", default=None, help="TOML config (default: built-in defaults)")
    b.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    b.add_argument("--walkers", default=None,
                   help=f"batch sizes, comma-separated (default: {GPU_WALKERS} on a GPU, "
                        f"{CPU_WALKERS} on a CPU)")
    b.add_argument("--steps", type=int, default=200, help="control ticks per timed call")
    b.add_argument("--repeats", type=int, default=5, help="timed calls (median reported)")
    b.add_argument("--physics-only", action="store_true", help="skip the whole-walker measurement")
    b.add_argument("--devices", type=inputs.devices, default=None, metavar="N|all",
                   help="shard the whole walker's batch over the first N local devices (physics "
                        "alone, the stock model and the warm-start processes stay on one)")
    b.add_argument("--cpu-peer", action="store_true", help="also step the model with mujoco.batch on all CPU cores")
    b.add_argument("--no-stock", action="store_true", help="skip the stock MJX humanoid reference")
    b.add_argument("--no-warm", action="store_true", help="skip the warm-cache first-step timing")
    b.add_argument("--json", help="write all numbers to this JSON file")
    b.add_argument("--append", help="append Markdown rows to this file (e.g. docs/benchmarks.md)")
    b.set_defaults(func=cmd_bench)
