"""A results directory and everything written into it: its lock, its manifest, its Parquet chunks.

:class:`RunDir` owns a directory for one writer (``flock`` on ``.lock``) and its JSON manifest,
written atomically and read back through one validating reader. :class:`SweepStore` adds a sweep's
layout::

    DIR/manifest.json          what ran (spec, base config, versions, git, chunk timings)
    DIR/chunks/chunk-NNNNN.parquet   one row per walker: "walker" (its id, unique in the sweep),
                               "point", "replica", "seed" (the walker's PRNG seed), "chunk", every
                               swept value under its dotted name (non-scalar values as JSON text)
                               and the metrics (``metrics.Results``, NaN as null)
    DIR/quarantine/            bad chunk files a resumed sweep moved aside (never deleted)
    DIR/processes/pNNN.json    a sweep shared by several processes: each one's sessions and timings

The runner (:mod:`mjx_walk.sweep.run`) writes through it; ``report``, ``view`` and ``tune`` read
through it. Tune directories use :class:`RunDir` with their own manifest name.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import sys
import time
from pathlib import Path
from typing import Any

from mjx_walk import configio
from mjx_walk.atomic import write_atomic, write_json_atomic
from mjx_walk.errors import UserError
from mjx_walk.provenance import git_revision, versions
from mjx_walk.sweep.spec import FORMAT, Spec, Walker, plain

MANIFEST = "manifest.json"
LOCK_NAME = ".lock"
CHUNKS = "chunks"
QUARANTINE = "quarantine"
PROCESSES = "processes"  # one record per process of a sweep shared by several
COMMIT_DELAY_ENV = "MJX_WALK_SWEEP_COMMIT_DELAY"  # test hook: pause (s) between temp write and rename
_OWN_CHUNK = re.compile(r"chunk-\d{5}\.parquet")


class SweepError(UserError, RuntimeError):
    """A results directory that cannot be written or read as asked (changed spec, lock, bad file)."""


def now() -> str:
    """The local time as a manifest stamps it."""
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def ids_text(ids: list[int]) -> str:
    """Walker ids as a short phrase: ``3`` or ``0-7 (8)``."""
    return f"{ids[0]}" if len(ids) == 1 else f"{min(ids)}-{max(ids)} ({len(ids)})"


def write_parquet_atomic(table, final: Path) -> None:
    """Write a table under ``final`` so that no partial file ever carries the final name."""
    import pyarrow.parquet as pq

    def pause():
        delay = float(os.environ.get(COMMIT_DELAY_ENV, "0") or 0)
        if delay > 0:
            time.sleep(delay)

    write_atomic(final, lambda f: pq.write_table(table, f), before_rename=pause)


# --------------------------------------------------------------------------- the directory


class RunDir:
    """A directory that one process writes at a time, with one JSON manifest."""

    def __init__(self, path: str | os.PathLike, manifest: str = MANIFEST, error: type = SweepError,
                 what: str = "sweep"):
        self.path = Path(path)
        self.manifest_path = self.path / manifest
        self.error = error
        self.what = what  # "sweep", "tune": in messages

    def lock(self, process: int | None = None):
        """Hold ``DIR/.lock`` (``DIR/.lock.pNNN`` for process NNN of a shared sweep) exclusively
        (``flock``) until the returned file is closed; it holds our pid. The kernel drops a ``flock`` when its process ends, however it ends (SIGKILL
        included), so a lock left by a dead writer is stale by construction and the next one
        takes it over. Only a live writer refuses a second one into the same folder."""
        import fcntl

        self.path.mkdir(parents=True, exist_ok=True)
        name = LOCK_NAME if process is None else f"{LOCK_NAME}.p{process:03d}"
        f = open(self.path / name, "a+")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.seek(0)
            holder = f.read().strip()[:40]
            f.close()
            who = f" (pid {holder})" if holder.isdigit() else ""
            as_p = "" if process is None else f" as process {process}"
            raise self.error(f"{self.path}: another {self.what}{who} is writing this directory{as_p}; "
                             f"wait for it to finish (or stop it), then rerun with --resume") from None
        f.seek(0)
        f.truncate()
        f.write(f"{os.getpid()}\n")
        f.flush()
        return f

    def has_manifest(self) -> bool:
        return self.manifest_path.exists()

    def read_manifest(self, require: dict[str, str] | None = None) -> dict:
        """The manifest as a dict, refused (``self.error`` naming the file) when it is unreadable,
        not a JSON object, or lacks a key of ``require`` (key -> what it holds)."""
        p = self.manifest_path
        if not p.exists():
            raise self.error(f"{self.path}: no {p.name} (not a {self.what} output directory)")
        try:
            man = json.loads(p.read_text(encoding="utf-8"))
        except OSError as e:
            raise self.error(f"{p}: cannot read: {e.strerror or e}") from None
        except ValueError as e:  # JSON or UTF-8
            raise self.error(f"{p}: not valid JSON ({e}); a {self.what}'s manifest as mjx-walk "
                             f"{self.what} writes it is expected") from None
        if not isinstance(man, dict):
            raise self.error(f"{p}: expected a JSON object, got {type(man).__name__}")
        for key, what in (require or {}).items():
            if key not in man:
                raise self.error(f"{p}: no {key!r} ({what}); not a manifest written by mjx-walk {self.what}")
        return man

    def write_manifest(self, man: dict) -> None:
        """Replace the manifest atomically (the one place it is written)."""
        self.manifest_path.parent.mkdir(parents=True, exist_ok=True)
        man["updated"] = now()
        write_json_atomic(self.manifest_path, man)


# --------------------------------------------------------------------------- a sweep's rows


def _arrow_type(values):
    import pyarrow as pa

    vs = list(values)
    if vs and all(isinstance(v, bool) for v in vs):
        return pa.bool_(), vs
    if vs and all(isinstance(v, int) and not isinstance(v, bool) for v in vs):
        return pa.int64(), vs
    if vs and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vs):
        return pa.float64(), [float(v) for v in vs]
    if vs and all(isinstance(v, str) for v in vs):
        return pa.string(), vs
    return pa.string(), [json.dumps(plain(v)) for v in vs]  # e.g. a speed profile


def axis_columns(spec: Spec) -> dict:
    """Arrow type and stored value of each axis, by name (fixed for the whole sweep)."""
    out = {}
    for a in spec.axes:
        typ, stored = _arrow_type(a.values)
        out[a.name] = (typ, dict(zip(range(len(a.values)), stored)))
    return out


def rows_table(spec: Spec, walkers: list[Walker], results, chunk: int):
    """One Arrow table of walker rows: ids, swept values, then the metrics (``metrics.Results``
    columns, NaN and None as nulls)."""
    import pyarrow as pa

    cols: dict[str, Any] = {}
    fields = []
    ids = {"walker": [w.index for w in walkers], "point": [w.point for w in walkers],
           "replica": [w.replica for w in walkers], "seed": [w.seed for w in walkers],
           "chunk": [chunk] * len(walkers)}
    for key, vals in ids.items():
        cols[key] = pa.array(vals, pa.int64())
        fields.append(pa.field(key, pa.int64()))
    acols = axis_columns(spec)
    for j, a in enumerate(spec.axes):
        typ, stored = acols[a.name]
        idx = [a.values.index(spec.points[w.point][j]) for w in walkers]
        cols[a.name] = pa.array([stored[i] for i in idx], typ)
        fields.append(pa.field(a.name, typ))
    if len(results) != len(walkers):
        raise SweepError(f"{len(results)} result rows for {len(walkers)} walkers")
    for f, arr in zip(*results.arrow_columns()):
        if f.name in cols:
            raise SweepError(f"metric {f.name!r} collides with a column name")
        cols[f.name] = arr
        fields.append(f)
    return pa.Table.from_arrays(list(cols.values()), schema=pa.schema(fields))


def new_manifest(spec: Spec, batch: int, digest: str | None = None, git: dict | None = None) -> dict:
    """The manifest of a fresh sweep directory (chunk timings and sessions still empty)."""
    import jax

    n = spec.n_walkers
    return {
        "format": FORMAT, "created": now(), "status": "running",
        "spec_path": spec.path and str(Path(spec.path).resolve()), "spec_text": spec.text,
        "spec": spec.to_dict(), "digest": digest or spec.digest(),
        "base_config": configio.to_dict(spec.base), "axes": spec.axis_names,
        "walkers": n, "points": len(spec.points), "replicas": spec.replicas,
        "chunk_size": batch, "chunks": math.ceil(n / batch), "duration_s": spec.duration,
        "ticks": spec.base.sim.ticks(spec.duration),
        "versions": versions(), "git": git if git is not None else git_revision(),
        "device": [str(d) for d in jax.devices()], "platform": jax.devices()[0].platform,
        "chunk_timings": {}, "sessions": [],
    }


# What each reader needs of a sweep manifest (the writer above always writes all of it).
NEEDS_REPORT = {"axes": "a list of the swept names", "walkers": "the walker count",
                "duration_s": "the simulated seconds", "spec": "the expanded spec"}
NEEDS_VIEW = {"base_config": "the sweep's base config as a table"}


def check_manifest(man: dict, where: Path, error: type = SweepError) -> dict:
    """The types of the keys a manifest has (a hand-edited or foreign file is refused by name)."""
    if "axes" in man:
        axes = man["axes"]
        if not (isinstance(axes, list) and all(isinstance(a, str) for a in axes)):
            raise error(f"{where}: 'axes' must be a list of swept names, got {axes!r:.80}")
    if "spec" in man:
        spec = man["spec"]
        if not (isinstance(spec, dict) and isinstance(spec.get("axes", []), list)
                and all(isinstance(a, dict) and "name" in a for a in spec.get("axes", []))):
            raise error(f"{where}: 'spec.axes' must be a list of axis tables with a 'name'")
    if "walkers" in man and (not isinstance(man["walkers"], int) or isinstance(man["walkers"], bool)):
        raise error(f"{where}: 'walkers' must be an integer, got {man['walkers']!r:.80}")
    if "duration_s" in man:
        d = man["duration_s"]
        if not isinstance(d, (int, float)) or isinstance(d, bool) or not math.isfinite(d):
            raise error(f"{where}: 'duration_s' must be a finite number, got {d!r:.80}")
    if "base_config" in man and not isinstance(man["base_config"], dict):
        raise error(f"{where}: 'base_config' must be a table (the sweep's base config)")
    return man


class SweepStore(RunDir):
    """A sweep's output directory: manifest, chunk files, quarantine."""

    def __init__(self, path: str | os.PathLike, chunks: str = CHUNKS):
        super().__init__(path, MANIFEST, SweepError, "sweep")
        self.chunks = self.path / chunks

    def chunk_path(self, k: int) -> Path:
        return self.chunks / f"chunk-{k:05d}.parquet"

    def write_chunk(self, k: int, table) -> Path:
        p = self.chunk_path(k)
        write_parquet_atomic(table, p)
        return p

    def manifest(self, require: dict[str, str] | None = None) -> dict:
        """The manifest, read and type-checked for a reader that needs ``require``."""
        return check_manifest(self.read_manifest(require), self.manifest_path)

    # ---- the writer's side

    def remove_stale_temps(self, chunks: list[int] | None = None) -> None:
        """Temp files left by a killed writer (call with the lock held: none is running); of a
        shared sweep, only those of this process's ``chunks`` (the others' writers may be live)."""
        stale = list(self.chunks.glob(".chunk-*.tmp"))
        if chunks is None:
            stale += list(self.path.glob(f".{MANIFEST}.*.tmp"))
        else:
            own = {f".{self.chunk_path(k).name}." for k in chunks}
            stale = [f for f in stale if any(f.name.startswith(o) for o in own)]
        for f in stale:
            with contextlib.suppress(OSError):
                f.unlink()

    def process_record(self, process: int) -> RunDir:
        """The record (sessions, chunk timings) of process ``process`` of a shared sweep."""
        return RunDir(self.path / PROCESSES, f"p{process:03d}.json", SweepError, "sweep")

    def process_records(self) -> list[dict]:
        """Every process record of a shared sweep (none for a one-process sweep)."""
        d = self.path / PROCESSES
        return [json.loads(f.read_text()) for f in sorted(d.glob("p*.json"))] if d.is_dir() else []

    def quarantine(self, p: Path, why: str) -> Path | None:
        """Move ``p`` to ``DIR/quarantine/`` (out of the rows) and say so; None if it cannot move."""
        q = self.path / QUARANTINE
        dest = q / f"{p.name}.{time.strftime('%Y%m%d-%H%M%S')}.{os.getpid()}"
        try:
            q.mkdir(exist_ok=True)
            os.replace(p, dest)
        except OSError as e:
            print(f"mjx-walk sweep: {p}: {why}; could not move it aside ({e}); it is rewritten",
                  file=sys.stderr)
            return None
        print(f"mjx-walk sweep: {p}: {why}; moved to {dest} and the chunk runs again", file=sys.stderr)
        return dest

    def chunk_done(self, k: int, expect: list[int]) -> bool:
        """Whether chunk ``k`` is on disk holding exactly walkers ``expect`` (a bad file is
        quarantined and the chunk counts as not done)."""
        import pyarrow.parquet as pq

        p = self.chunk_path(k)
        if not p.exists():
            return False
        why = None
        try:
            w = pq.read_table(p, columns=["walker"]).column("walker").to_pylist()
        except Exception as e:  # noqa: BLE001 - truncated, garbage, foreign: run the chunk again
            msg = str(e).splitlines()[0][:120] if str(e) else type(e).__name__
            why = f"unreadable ({msg})"
        else:
            if w != expect:
                why = (f"holds walkers {ids_text(w) if w else 'none'}, not {ids_text(expect)} "
                       f"(not this sweep's chunk {k})")
        if why is not None:
            self.quarantine(p, why)
            return False
        return True

    def foreign_files(self, n_chunks: int) -> list[Path]:
        """Files in the chunks folder that are not a chunk name of this sweep (nor a hidden temp)."""
        own = {self.chunk_path(k).name for k in range(n_chunks)}
        return sorted(f for f in self.chunks.iterdir() if f.name not in own and not f.name.startswith("."))

    def check_for(self, spec: Spec, digest: str, batch: int | None, default_batch: int):
        """The existing manifest (None for a fresh directory) and the chunk size to use; refuses
        a directory that holds another sweep, another chunk size, or chunks without a manifest."""
        n = spec.n_walkers
        old = None
        if self.has_manifest():
            try:
                old = self.read_manifest()
            except SweepError as e:
                raise SweepError(f"{e}; use a new --out") from None
            if old.get("digest") != digest:
                raise SweepError(
                    f"{self.path} holds a different sweep ({old.get('walkers')} walkers of "
                    f"{old.get('spec_path')!r}, hash {str(old.get('digest'))[:12]}; this spec: {n} "
                    f"walkers, hash {digest[:12]}). Not mixing results: use a new --out")
            if batch is not None and min(batch, n) != old["chunk_size"]:
                raise SweepError(f"{self.path} was started with --batch {old['chunk_size']}; resume "
                                 f"with that chunk size (or leave --batch out), or use a new --out")
            return old, old["chunk_size"]
        if self.chunks.is_dir() and any(self.chunks.glob("chunk-*.parquet")):
            raise SweepError(f"{self.chunks} holds chunk files but {self.path} has no {MANIFEST}; "
                             "not mixing results: use a new --out")
        batch = min(batch or spec.batch or default_batch, n)
        if batch < 1:
            raise SweepError("--batch must be >= 1")
        return None, batch

    # ---- the readers' side

    def chunk_files(self) -> list[Path]:
        """The Parquet files of the chunks folder: the sweep's own names first (in order), then
        any other (a copy, a foreign file), so that a copy never hides the original. Hidden names
        (a chunk being written) are not rows."""
        if not self.chunks.is_dir():
            return []
        files = [f for f in self.chunks.glob("*.parquet") if not f.name.startswith((".", "_"))]
        return sorted(files, key=lambda f: (_OWN_CHUNK.fullmatch(f.name) is None, f.name))

    def read_rows(self, skipped: list | None = None):
        """All finished rows as one Arrow table (sorted by walker).

        A chunk file that cannot be read (truncated, not Parquet), holds other columns than the
        first good chunk, or repeats walkers already read (a stray copy) is left out; ``skipped``
        (a list) receives ``(path, reason)`` for each one.
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        files = self.chunk_files()
        if not files:
            raise SweepError(f"{self.path}: no finished chunks under {self.chunks}")
        tables, seen, schema = [], {}, None
        skip = skipped if skipped is not None else []
        for f in files:
            try:
                t = pq.read_table(f)
            except Exception as e:  # noqa: BLE001 - truncated, garbage, unreadable
                skip.append((f, f"unreadable ({str(e).splitlines()[0][:120] if str(e) else type(e).__name__})"))
                continue
            if "walker" not in t.column_names:
                skip.append((f, "not a chunk of this sweep (no 'walker' column)"))
                continue
            if schema is not None and set(t.column_names) != set(schema.names):
                skip.append((f, "not a chunk of this sweep (its columns differ from the other chunks')"))
                continue
            ids = t.column("walker").to_pylist()
            again = sorted(w for w in set(ids) if w in seen)
            if again or len(set(ids)) < len(ids):
                first = seen[again[0]].name if again else f.name
                what = f"walkers {ids_text(again)} already read from {first}" if again else "repeated walker ids"
                skip.append((f, f"duplicate: {what}"))
                continue
            schema = schema or t.schema
            seen.update((w, f) for w in ids)
            tables.append(t)
        if not tables:
            raise SweepError(f"{self.path}: no readable chunks under {self.chunks} "
                             f"({'; '.join(f'{p.name}: {r}' for p, r in skip)})")
        try:
            t = pa.concat_tables([t.select(schema.names) for t in tables], promote_options="permissive")
        except (pa.ArrowInvalid, pa.ArrowTypeError) as e:
            raise SweepError(f"{self.path}: the chunks under {self.chunks} do not fit together: {e}") from None
        return t.sort_by("walker")

    def read(self, require: dict[str, str] | None = None, skipped: list | None = None):
        """``(manifest, results)`` for a reader: the manifest checked for ``require``, the rows
        of :meth:`read_rows` as ``metrics.Results`` columns (ids, swept values, metrics)."""
        from mjx_walk.metrics import Results

        man = self.manifest(require)
        return man, Results.from_arrow(self.read_rows(skipped))


def read_rows(out_dir: str | os.PathLike, skipped: list | None = None):
    """All finished rows of the sweep directory ``out_dir`` (see :meth:`SweepStore.read_rows`)."""
    return SweepStore(out_dir).read_rows(skipped)
