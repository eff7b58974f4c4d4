"""Running a sweep: chunks of walkers through one compiled rollout, each chunk's rows written
to the store as it finishes, so that a killed sweep resumes where it stopped."""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

from mjx_walk.provenance import git_revision
from mjx_walk.sweep.spec import Spec, Walker
from mjx_walk.sweep.store import SweepError, SweepStore, new_manifest, now, rows_table

DEFAULT_BATCH = 256


@dataclasses.dataclass
class SweepResult:
    out: Path
    walkers: int
    chunks: int
    chunk_size: int
    ran: list[int]  # chunks run now
    skipped: list[int]  # chunks already finished
    compile_count: int  # programs the engine prepared during this call (compiled or loaded)
    wall_s: float
    manifest: dict
    loaded_count: int = 0  # ... of which loaded whole from the executable cache


def chunk_params(eng, spec: Spec, walkers: list[Walker], batch: int):
    """Params of a chunk's walkers, padded to ``batch`` with copies of the last walker."""
    by_point = {}
    plist = []
    for w in walkers:
        if w.point not in by_point:
            by_point[w.point] = eng.params_from_config(spec.point_cfgs[w.point], 0)
        p = by_point[w.point]
        plist.append(p.replace(seed=np.uint32(w.seed)))
    plist += [plist[-1]] * (batch - len(plist))
    return eng.stack(plist)


def run_sweep(spec: Spec, out_dir: str | os.PathLike, batch: int | None = None,
              resume: bool = False, engine=None, progress=None,
              on_chunk: Callable[[int], None] | None = None, devices=None,
              process_id: int = 0, num_processes: int = 1) -> SweepResult:
    """Run (or resume) ``spec`` into ``out_dir``; finished chunks are skipped.

    ``process_id`` of ``num_processes`` (several processes, on one host or many, sharing
    ``out_dir`` on one file system): this process runs the chunks k with
    ``k % num_processes == process_id`` and keeps its own lock and record
    (``DIR/processes/pNNN.json``); ``manifest.json`` is written by whichever process finds none
    (each would write the same spec, digest and chunk size), and the chunk files of all of them
    are the sweep's rows, read as one dataset. Walkers never interact, so the processes do not
    talk to each other (see ``mjx-walk sweep --coordinator`` for ``jax.distributed``).

    ``devices``: shard each chunk's walkers over the first N local devices (``"all"``: every
    one; ``None``/1: one device, the default path); refused (``engine.DeviceError``) before any
    chunk runs when the process sees fewer. A chunk is padded to a multiple of N by the engine
    and the padding dropped, so the rows and chunk files are those of a one-device sweep.

    ``progress``: a :class:`mjx_walk.progress.Reporter` (or a stream to draw one on; ``None``:
    silent) for the compile stage and the walkers' bar.

    Raises :class:`SweepError` when ``out_dir`` holds another sweep or a different chunk size.
    ``engine``: an :class:`~mjx_walk.engine.Engine` for the spec's robot/sim (built if None).
    """
    from mjx_walk.engine import resolve_devices

    t_start = time.perf_counter()
    if engine is None:
        n_dev = resolve_devices(devices)  # refused before the directory is touched
    else:
        n_dev = getattr(engine, "devices", 1)
        if devices is not None and resolve_devices(devices) != n_dev:
            raise SweepError(f"the given engine shards over {n_dev} device(s), not {devices}")
    if not (isinstance(num_processes, int) and num_processes >= 1
            and isinstance(process_id, int) and 0 <= process_id < num_processes):
        raise SweepError(f"process id {process_id!r} of {num_processes!r} processes: need "
                         "0 <= id < count")
    shared = num_processes > 1
    store = SweepStore(out_dir)
    out = store.path
    digest = spec.digest()
    n = spec.n_walkers
    if resume and not store.has_manifest():
        raise SweepError(f"--resume: nothing to resume in {out} (no manifest.json)")
    store.chunks.mkdir(parents=True, exist_ok=True)
    # held until the end: one writer per directory, or per process of a shared sweep
    lock = store.lock(process_id if shared else None)
    try:
        old, batch = store.check_for(spec, digest, batch, DEFAULT_BATCH)
        if old is not None and old.get("processes", 1) != num_processes:
            raise SweepError(f"{out} was started by {old.get('processes', 1)} process(es), not "
                             f"{num_processes}: resume it with the same --num-processes, or use a new --out")
    except BaseException:
        lock.close()
        raise
    try:
        n_chunks = math.ceil(n / batch)
        mine = [k for k in range(n_chunks) if k % num_processes == process_id]
        store.remove_stale_temps(mine if shared else None)
        walkers = spec.walkers()
        todo = []
        skipped = []
        for k in mine:
            ids = list(range(k * batch, min((k + 1) * batch, n)))
            (skipped if old is not None and store.chunk_done(k, ids) else todo).append(k)
        for f in store.foreign_files(n_chunks):  # a copy, a stray file: never read as rows here
            print(f"mjx-walk sweep: ignoring {f}: not a chunk of this sweep (report skips it too)",
                  file=sys.stderr)
        import jax

        git = git_revision()
        session = {"started": now(), "pid": os.getpid(), "git": git, "resume": old is not None,
                   "chunks_todo": len(todo), "device": [str(d) for d in jax.devices()],
                   "sharded_over": n_dev, **({"process": process_id} if shared else {})}
        if old is not None and todo and old.get("git", {}).get("revision") != git.get("revision"):
            print(f"mjx-walk sweep: warning: resuming at git revision {git.get('revision')} "
                  f"(started at {old.get('git', {}).get('revision')})", file=sys.stderr)
        if old is None:
            old = new_manifest(spec, batch, digest=digest, git=git)
            if shared:
                old["processes"] = num_processes
                store.write_manifest(old)  # the sweep's description; this process's record below
        record = store.process_record(process_id) if shared else store
        man = old if not shared else (record.read_manifest() if record.has_manifest() else
                                      {"process": process_id, "chunks": mine, "chunk_timings": {},
                                       "sessions": [], "ticks": old["ticks"]})
        man["sessions"].append(session)
        man["status"] = "running" if todo else "complete"
        record.write_manifest(man)

        from mjx_walk.progress import Reporter

        rep = progress if isinstance(progress, Reporter) else Reporter(progress, quiet=progress is None)
        done = sum(min((k + 1) * batch, n) - k * batch for k in skipped)
        n_mine = sum(min((k + 1) * batch, n) - k * batch for k in mine)  # all n, unshared
        bar = rep.bar("sweep", n_mine, "walkers")
        compile0 = None
        eng = engine
        if todo:
            if eng is None:
                from mjx_walk.engine import Engine

                with rep.stage("building the model"):
                    eng = Engine(spec.base, devices=n_dev)
            elif (eng.cfg.robot != spec.base.robot) or (eng.cfg.sim != spec.base.sim):
                raise SweepError("the given engine was built for another robot/sim config")
            compile0, loaded0 = eng.compile_count, eng.loaded_count
        try:
            for k in todo:
                ws = walkers[k * batch:(k + 1) * batch]
                params = chunk_params(eng, spec, ws, batch)
                c_before = eng.compile_count
                label = f"chunk {k + 1}/{n_chunks}"

                def cb(sim_t, total, wall, _label=label, _done=done, _n=len(ws)):
                    bar.update(_done + _n * sim_t / max(total, 1e-9), f"{_label}: {sim_t:.1f}/{total:.1f} s")

                # chunks are padded to the chunk size already (chunk_params): no engine padding
                res = eng.run(params, spec.duration, record=0, progress=cb, stage=rep.stage, pad=False)
                store.write_chunk(k, rows_table(spec, ws, res.metrics.take(slice(0, len(ws))), k))  # padding dropped
                compiled_now = eng.compile_count > c_before
                run_s = res.wall_s - (res.compile_s if compiled_now else 0.0)
                done += len(ws)
                man["chunk_timings"][f"{k:05d}"] = {
                    "walkers": len(ws), "padded": batch - len(ws), "wall_s": res.wall_s,
                    "compile_s": res.compile_s if compiled_now else 0.0, "run_s": run_s,
                    "walker_steps_per_s": len(ws) * res.ticks / max(run_s, 1e-9),
                    "finished": now(), "session": len(man["sessions"]) - 1}
                man["chunks_done"] = len(man["chunk_timings"])
                if k == todo[-1]:
                    man["status"] = "complete"
                session["compile_count"] = eng.compile_count - compile0
                record.write_manifest(man)
                bar.update(done, f"{label} written")
                bar.log(f"  {label} done: {done}/{n_mine} walkers, "
                        f"{len(ws) * res.ticks / max(run_s, 1e-9):,.0f} walker-steps/s")
                if on_chunk is not None:
                    on_chunk(k)
        finally:
            bar.close()
        man["status"] = "complete"
        record.write_manifest(man)
    finally:
        lock.close()
    return SweepResult(out=out, walkers=n, chunks=n_chunks, chunk_size=batch, ran=todo,
                       skipped=skipped, compile_count=(eng.compile_count - compile0) if todo else 0,
                       loaded_count=(eng.loaded_count - loaded0) if todo else 0,
                       wall_s=time.perf_counter() - t_start, manifest=man)
