"""``mjx-walk sweep`` and ``mjx-walk report``: the command-line edge of sweeps and reports."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from mjx_walk import inputs


def register(sub) -> None:
    """Add the ``sweep`` and ``report`` subcommands to the ``mjx-walk`` parser."""
    s = sub.add_parser(
        "sweep", help="run a parameter sweep (sweeps/*.toml) into Parquet chunks (resumable)",
        description="Expand a sweep spec to walkers, run them in chunks of at most --batch walkers "
                    "through one compiled rollout, write DIR/chunks/chunk-NNNNN.parquet (one row "
                    "per walker) and DIR/manifest.json. A rerun into the same DIR skips finished "
                    "chunks; a different spec in the same DIR is refused.")
    s.add_argument("spec", help="sweep spec (TOML, see sweeps/)")
    s.add_argument("--out", required=True, metavar="DIR", help="output directory")
    s.add_argument("--batch", type=inputs.count(1), metavar="B",
                   help="walkers per chunk (default: the spec's batch, else 256; capped at the "
                        "walker count)")
    s.add_argument("--devices", type=inputs.devices, default=None, metavar="N|all",
                   help="shard each chunk's walkers over the first N local devices (default: "
                        "one; a chunk is padded to a multiple of N)")
    m = s.add_argument_group(
        "several processes (hosts) sharing DIR on one file system",
        "process P of N runs the chunks k with k % N == P; the rows of all are read as one sweep "
        "(docs/architecture.md, 'Several hosts'). Defaults from $MJX_WALK_PROCESS_ID, "
        "$MJX_WALK_NUM_PROCESSES and $JAX_COORDINATOR_ADDRESS.")
    m.add_argument("--num-processes", type=inputs.count(1), metavar="N", help="processes sharing the sweep")
    m.add_argument("--process-id", type=inputs.count(0), metavar="P", help="this process, 0..N-1")
    m.add_argument("--coordinator", metavar="HOST:PORT|auto",
                   help="call jax.distributed.initialize with this coordinator (process 0's host) "
                        "and take N and P from JAX; 'auto': JAX's cluster detection (SLURM, "
                        "Open MPI, ...). Not needed for the split itself: walkers never interact")
    s.add_argument("--base", metavar="CONFIG",
                   help="run the spec around this config instead of its own base (e.g. the same "
                        "robustness map for configs/paper.toml and a tuned config)")
    s.add_argument("--resume", action="store_true",
                   help="continue the sweep already in DIR (refused if DIR holds none)")
    s.add_argument("--dry-run", action="store_true",
                   help="check and expand the spec, print the walker count, run nothing")
    s.set_defaults(func=cmd_sweep)

    r = sub.add_parser(
        "report", help="heat maps / line plots and a ranked table of a sweep directory",
        description="Reads DIR/chunks and DIR/manifest.json; writes PNGs and best.csv to "
                    "DIR/report/ and prints the best settings.")
    r.add_argument("dir", metavar="DIR", help="a sweep output directory")
    r.add_argument("--x", metavar="NAME", help="swept parameter on the x axis (default: first axis)")
    r.add_argument("--y", metavar="NAME", help="swept parameter on the y axis (default: second axis)")
    r.add_argument("--top", type=inputs.count(1), default=10, metavar="N", help="rows of the printed table")
    r.set_defaults(func=cmd_report)


def cmd_sweep(a) -> int:
    """Run a sweep; exit 2 on a bad spec or a refused output directory."""
    from mjx_walk import sweep

    if a.batch is not None and a.batch < 1:
        print("mjx-walk sweep: --batch must be >= 1", file=sys.stderr)
        return 2
    process_id, num_processes = (0, 1) if a.dry_run else processes(a)  # before JAX starts
    try:
        if a.base is not None and not os.path.isfile(a.base):
            raise sweep.SpecError(f"--base: config file not found: {a.base}")
        spec = sweep.load_spec(a.spec, base=a.base)
    except sweep.SpecError as e:
        print(f"mjx-walk sweep: spec error: {e}", file=sys.stderr)
        return 2
    if not a.dry_run and not (a.resume and not os.path.isdir(a.out)):  # (--resume: refused below)
        try:
            inputs.make_out_dir(a.out)  # before JAX starts, not after the first chunk
        except inputs.InputError as e:
            print(f"mjx-walk sweep: {e}", file=sys.stderr)
            return 2
    axes = ", ".join(f"{ax.name} ({len(ax.values)})" for ax in spec.axes) or "none"
    print(f"mjx-walk sweep {spec.name}: {spec.n_walkers} walkers = {len(spec.points)} points x "
          f"{spec.replicas} replicas; axes: {axes}; {spec.duration:g} s simulated each",
          file=sys.stderr)
    if a.dry_run:
        print(spec.n_walkers)
        return 0
    from mjx_walk import engine

    try:
        from mjx_walk.progress import Reporter

        res = sweep.run_sweep(spec, a.out, batch=a.batch, resume=a.resume,
                              progress=Reporter(quiet=getattr(a, "quiet", False)),
                              devices=a.devices, process_id=process_id, num_processes=num_processes)
    except engine.DeviceError as e:  # before the sweep claims anything but its folder
        print(f"mjx-walk sweep: {e}", file=sys.stderr)
        return 2
    except sweep.SweepError as e:
        print(f"mjx-walk sweep: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a full disk, a folder made read-only mid-sweep: finished chunks stay whole
        kept, cmd = _resume_hint(a)
        print(f"mjx-walk sweep: cannot write into {a.out}: {e.strerror or e} "
              f"({e.filename or 'a chunk or the manifest'}); {kept} finished chunk(s) kept; once "
              f"it can be written, resume: {cmd}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        kept, cmd = _resume_hint(a)
        print(f"\nmjx-walk sweep: interrupted; the chunk being run was discarded, {kept} finished "
              f"chunk(s) kept in {a.out}; to resume: {cmd}", file=sys.stderr)
        return 130
    t = res.manifest["chunk_timings"]
    rate = sum(v["walkers"] for v in t.values()) * res.manifest["ticks"] / max(
        sum(v["run_s"] for v in t.values()), 1e-9)
    print(f"mjx-walk sweep: {res.walkers} walkers in {res.chunks} chunk(s) of {res.chunk_size}: "
          f"{len(res.ran)} run, {len(res.skipped)} already done; {res.compile_count} compilation(s)"
          f"{f' ({res.loaded_count} loaded whole)' if res.loaded_count else ''}; "
          f"{res.wall_s:.1f} s; {rate:,.0f} walker-steps/s", file=sys.stderr)
    print(f"rows: {res.out / 'chunks'}  manifest: {res.out / 'manifest.json'}")
    return 0


def processes(a) -> tuple[int, int]:
    """This process's id and the process count, from the flags, else the environment; with a
    coordinator, ``jax.distributed.initialize`` first and both from JAX (``UsageError`` when the
    two disagree or are incomplete)."""
    from mjx_walk.cli import UsageError

    def env_int(name):
        v = os.environ.get(name)
        if v is None or v == "":
            return None
        if not v.isdigit():
            raise UsageError(f"${name}={v!r}: expected an integer >= 0")
        return int(v)

    pid = a.process_id if getattr(a, "process_id", None) is not None else env_int("MJX_WALK_PROCESS_ID")
    nproc = a.num_processes if getattr(a, "num_processes", None) is not None else env_int("MJX_WALK_NUM_PROCESSES")
    coord = getattr(a, "coordinator", None) or os.environ.get("JAX_COORDINATOR_ADDRESS") or None
    if coord is not None:
        import jax

        kw = {} if coord == "auto" else {"coordinator_address": coord, "num_processes": nproc,
                                         "process_id": pid}
        if coord != "auto" and (pid is None or nproc is None):
            raise UsageError("--coordinator HOST:PORT needs --num-processes and --process-id (or "
                             "$MJX_WALK_NUM_PROCESSES, $MJX_WALK_PROCESS_ID), or 'auto'")
        jax.distributed.initialize(**kw)
        # Each process runs its own chunks on its own devices: the model and the constants live
        # on a local device (JAX's default, jax.devices()[0], is process 0's).
        jax.config.update("jax_default_device", jax.local_devices()[0])
        pid, nproc = jax.process_index(), jax.process_count()
    if pid is None and nproc is None:
        return 0, 1
    if pid is None or nproc is None:
        raise UsageError("--process-id and --num-processes go together (a process of a sweep "
                         "shared by several)")
    if not 0 <= pid < nproc:
        raise UsageError(f"--process-id {pid}: must be below --num-processes {nproc}")
    return pid, nproc


def _resume_hint(a) -> tuple[int, str]:
    """Finished chunk files in ``a.out`` and the command that resumes the sweep."""
    import shlex

    kept = len(list((Path(a.out) / "chunks").glob("chunk-*.parquet")))
    cmd = ["mjx-walk", "sweep", a.spec, "--out", a.out, "--resume"]
    if a.batch is not None:
        cmd += ["--batch", str(a.batch)]
    if getattr(a, "base", None) is not None:
        cmd += ["--base", a.base]
    if getattr(a, "devices", None) is not None:
        cmd += ["--devices", str(a.devices)]
    for flag in ("num_processes", "process_id", "coordinator"):
        if getattr(a, flag, None) is not None:
            cmd += [f"--{flag.replace('_', '-')}", str(getattr(a, flag))]
    return kept, shlex.join(cmd)


def cmd_report(a) -> int:
    """Draw a sweep directory's report; exit 2 on a missing directory or an unknown axis."""
    from mjx_walk import report

    try:
        rep = report.sweep_report(a.dir, x=a.x, y=a.y, top=a.top)
    except report.ReportError as e:
        print(f"mjx-walk report: {e}", file=sys.stderr)
        return 2
    for path, why in rep.skipped:
        print(f"mjx-walk report: skipped {path}: {why}", file=sys.stderr)
    print(rep.table_text)
    for p in rep.files:
        print(f"wrote {p}")
    return 0
