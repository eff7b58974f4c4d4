"""Compiled executables kept on disk, so that a rerun skips tracing, lowering and compilation.

JAX's persistent compilation cache (``engine.enable_compilation_cache``) skips only XLA's
compilation: its key is built from the lowered program, so every process still traces and lowers
the rollout (seconds; docs/benchmarks.md). This module stores the
*compiled* executable (``jax.experimental.serialize_executable``) under a key that stands for
everything the program depends on and that is not an input of it:

- the source of this package's modules but those that only drive or present runs
  (``EDGE_MODULES``): a change to the others is a new key,
- the installed versions the sweep manifests record (``provenance.versions``: python, mujoco, MJX,
  jax, jaxlib, numpy, ...), the backend, its device kind and count, ``XLA_FLAGS`` and the jax
  options that change lowering,
- what the caller passes as ``static`` (the engine passes the compiled MjModel's bytes, the
  ``robot`` and ``sim`` config sections and the segment's shape),
- the structure, shapes and dtypes of the arguments (the walker batch size among them).

Gains and scenario values are traced inputs, so one stored executable serves every sweep point of
one batch shape. A file that cannot be read or loaded is ignored and rewritten; files are written
to a temporary name and renamed, so a run killed mid-write leaves no half file behind.

Only freshly compiled executables are stored: an XLA:CPU executable that JAX's own cache loaded
serialises without its object code (jaxlib 0.10.2: "Function ... not found" when the reloaded copy
runs). So a miss here compiles with JAX's persistent cache skipped for that one program (a
private switch of ``jax._src.compilation_cache``; where it is missing, JAX's cache hit events are
watched instead and such an executable is used but not stored).
"""

from __future__ import annotations

import contextlib
import hashlib
import hmac
import json
import os
import pickle
import re
import time
from pathlib import Path
from typing import Any, Callable

import jax
import jax.monitoring
from jax.experimental import serialize_executable

from mjx_walk.atomic import write_atomic
from mjx_walk.provenance import versions

_DIR: str | None = None
_CODE_HASH: str | None = None
FORMAT = 1  # bump when the file layout below changes
STALE_TMP_S = 3600.0  # a .tmp file this old in the store is a killed writer's leftover
MAX_BYTES_DEFAULT = 4 << 30  # the directory is trimmed to this, oldest use first ($MJX_WALK_EXEC_CACHE_MAX_MB)

stats = {"hits": 0, "misses": 0, "errors": 0}  # this process's lookups (for tests and reports)
_JAX_CACHE_HITS = [0]

# modules that only drive runs or present results: editing them does not change a program
EDGE_MODULES = ("__main__.py", "cli.py", "sweep_cli.py", "view_cli.py", "sweep/", "report.py",
                "viz.py", "fig7.py", "render.py", "plots.py", "bench.py", "configio.py", "progress.py",
                "provenance.py", "runtime.py")


def _count_jax_cache_hits(event: str, **kwargs) -> None:
    if event == "/jax/compilation_cache/cache_hits":
        _JAX_CACHE_HITS[0] += 1


jax.monitoring.register_event_listener(_count_jax_cache_hits)


@contextlib.contextmanager
def _jax_cache_skipped():
    """JAX's persistent compilation cache neither read nor written inside (private switch)."""
    try:
        from jax._src import compilation_cache as cc

        lock, saved = cc._cache_initialized_mutex, (cc._cache_checked, cc._cache_used)
    except (ImportError, AttributeError):
        yield
        return
    with lock:
        cc._cache_checked, cc._cache_used = True, False
    try:
        yield
    finally:
        with lock:
            cc._cache_checked, cc._cache_used = saved


def _prepare_runtime() -> None:
    """Set up what lowering would have set up before a stored program runs.

    jaxlib points its CPU LAPACK kernels (``potrf`` for MJX's Cholesky at small batches) at
    scipy's LAPACK only when it lowers a linear-algebra op; a process that only loads programs
    never lowers one, and the loaded program would call a null pointer (segfault).
    """
    if jax.default_backend() == "cpu":
        from jaxlib import lapack

        lapack._lapack.initialize()


def set_dir(path: str | None) -> None:
    """Where executables are kept (``None``: off)."""
    global _DIR
    _DIR = path
    if path:
        try:
            os.makedirs(path, exist_ok=True)
        except OSError:  # not creatable (a file there, no permission): no store
            _DIR = None
            return
        with contextlib.suppress(OSError):  # the bound holds at start-up too, not only after a store
            trim(path)


def get_dir() -> str | None:
    """The directory in use, or ``None`` when the executable cache is off."""
    if os.environ.get("MJX_WALK_EXEC_CACHE", "1") in ("0", "off", "false"):
        return None
    return _DIR


def code_hash() -> str:
    """SHA-256 over the source of the ``mjx_walk`` package's modules but ``EDGE_MODULES`` (cached)."""
    global _CODE_HASH
    if _CODE_HASH is None:
        h = hashlib.sha256()
        root = Path(__file__).resolve().parent
        for f in sorted(root.rglob("*.py")):
            rel = f.relative_to(root).as_posix()
            if rel in EDGE_MODULES or any(rel.startswith(e) for e in EDGE_MODULES if e.endswith("/")):
                continue
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
        _CODE_HASH = h.hexdigest()
    return _CODE_HASH


def environment() -> dict[str, Any]:
    """What, besides the code and the inputs, decides the compiled program."""
    dev = jax.local_devices()[0]
    return {
        "format": FORMAT,
        "code": code_hash(),
        "versions": versions(),
        "backend": jax.default_backend(),
        "device_kind": dev.device_kind,
        "device_count": jax.device_count(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "jax_options": {k: str(getattr(jax.config, k)) for k in (
            "jax_enable_x64", "jax_default_matmul_precision", "jax_numpy_rank_promotion")},
    }


def key(static: Any, args: tuple) -> str:
    """Hex key of one program: ``static`` (its repr must be deterministic) + arguments' avals."""
    leaves, tree = jax.tree.flatten(args)
    avals = [(tuple(x.shape), str(x.dtype)) for x in leaves]
    # a treedef prints its static leaves by object address (MJX wraps numpy arrays); their
    # contents come from the model, which the caller's ``static`` stands for
    tree_text = re.sub(r" at 0x[0-9a-fA-F]+", "", str(tree))
    text = repr((environment(), static, tree_text, avals))
    return hashlib.sha256(text.encode()).hexdigest()[:32]


# how a part of a program's key is named when it alone differs from the nearest stored program
PART_NAMES = {"code": "code", "versions": "package versions", "device": "device or XLA flags",
              "model": "model", "robot": "[robot]", "sim": "[sim]", "program": "program",
              "walkers": "batch size", "recorded walkers": "recording"}


def parts(static: Any) -> dict[str, str]:
    """The named parts of a program's key (short digests; small values as they are)."""
    env = environment()
    out = {"code": env["code"][:12],
           "versions": hashlib.sha256(repr(env["versions"]).encode()).hexdigest()[:12],
           "device": hashlib.sha256(repr({k: v for k, v in env.items()
                                          if k not in ("code", "versions")}).encode()).hexdigest()[:12]}
    items = static.items() if isinstance(static, dict) else [("static", static)]
    for name, v in items:
        out[name] = v if isinstance(v, (int, str)) and len(str(v)) <= 16 else \
            hashlib.sha256(repr(v).encode()).hexdigest()[:12]
    return out


def miss_reason(static: Any) -> str | None:
    """Why no stored program matches ``static`` (``None``: one does, it will be loaded).

    Compares the key's parts with those of every stored program (``*.json`` beside the
    executables) and names the parts in which the nearest one differs, e.g. ``"new batch size
    (8)"``; ``"nothing stored yet"`` for an empty store, ``"program store off"`` without one.
    """
    d = get_dir()
    if d is None:
        return "program store off (MJX_WALK_EXEC_CACHE=0)"
    mine = parts(static)
    best = None
    for f in Path(d).glob("*.json"):
        if not os.path.exists(str(f)[:-5] + ".exe"):
            continue
        try:
            theirs = json.loads(f.read_text())["parts"]
        except (OSError, ValueError, KeyError, TypeError):
            continue
        diff = [k for k in mine if theirs.get(k) != mine[k]]
        if best is None or len(diff) < len(best):
            best = diff
        if not diff:
            return None
    if best is None:
        return "nothing stored yet"
    small = lambda k: f" ({mine[k]})" if isinstance(mine[k], int) else ""
    return "new " + ", ".join(PART_NAMES.get(k, k) + small(k) for k in best)


KEY_FILE = ".key"  # in the program store: 32 random bytes, readable by its owner only


def _secret() -> bytes | None:
    """This store's signing key (created on first use, mode 0600); ``None`` if it is not
    private to this user (then nothing is stored or loaded)."""
    d = get_dir()
    if d is None:
        return None
    path = os.path.join(d, KEY_FILE)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(os.urandom(32))
    except FileExistsError:
        pass
    except OSError:
        return None
    try:
        st = os.stat(path)
        if st.st_uid != os.getuid() or st.st_mode & 0o077:
            return None
        with open(path, "rb") as f:
            key = f.read()
    except OSError:
        return None
    return key if len(key) == 32 else None


def _authentic(payload: bytes, sidecar: str) -> bool:
    """Whether ``payload`` carries this store's HMAC-SHA256 in its JSON sidecar."""
    key = _secret()
    if key is None:
        return False
    try:
        with open(sidecar) as f:
            mac = json.load(f)["hmac"]
    except (OSError, ValueError, KeyError, TypeError):
        return False
    return isinstance(mac, str) and hmac.compare_digest(mac, hmac.new(key, payload, hashlib.sha256).hexdigest())


def compile_cached(fn: Callable, args: tuple, static: Any) -> tuple[Callable, str]:
    """``fn.lower(*args).compile()``, or the stored executable of the same key.

    Returns the compiled callable and ``"hit"``, ``"miss"`` (compiled and stored), ``"off"``
    (no directory), ``"unsupported"`` (this program cannot be serialised), ``"unstored"`` (JAX's
    cache supplied it; see the module docstring) or ``"unsigned"`` (the store's key is missing or
    readable by others: nothing stored). A stored file is unpickled only after its HMAC-SHA256
    (keyed by the store's private ``.key``, in the JSON sidecar) checks out, so a file planted in
    the folder is recompiled over, never run.
    """
    d = get_dir()
    if d is None:
        return fn.lower(*args).compile(), "off"
    k = key(static, args)
    path = os.path.join(d, k + ".exe")
    if os.path.exists(path):
        try:
            with open(path, "rb") as f:
                data = f.read()
            if not _authentic(data, path[:-4] + ".json"):  # never unpickle what we did not write
                raise ValueError("stored program not signed by this cache's key")
            _prepare_runtime()
            blob, in_tree, out_tree = pickle.loads(data)
            compiled = serialize_executable.deserialize_and_load(blob, in_tree, out_tree)
            os.utime(path)  # its last use, for trimming
            stats["hits"] += 1
            return compiled, "hit"
        except Exception:  # unreadable, truncated or from another runtime: recompile, rewrite
            stats["errors"] += 1
    hits = _JAX_CACHE_HITS[0]
    with _jax_cache_skipped():
        compiled = fn.lower(*args).compile()
    stats["misses"] += 1
    if _JAX_CACHE_HITS[0] != hits:  # loaded by JAX's cache after all: not safe to re-serialise
        return compiled, "unstored"
    try:
        payload = pickle.dumps(serialize_executable.serialize(compiled))
    except (ValueError, NotImplementedError, TypeError, pickle.PicklingError):
        return compiled, "unsupported"
    secret = _secret()
    if secret is None:
        return compiled, "unsigned"
    side = {"parts": parts(static), "hmac": hmac.new(secret, payload, hashlib.sha256).hexdigest()}
    for data, dest in ((json.dumps(side).encode(), path[:-4] + ".json"), (payload, path)):
        try:
            write_atomic(dest, lambda f, data=data: f.write(data))
        except OSError:  # a read-only or full store: the program still runs, from memory
            return compiled, "unstored"
    with contextlib.suppress(OSError):
        trim(d)
    return compiled, "miss"


def trim(d: str, max_bytes: int | None = None) -> list[str]:
    """Delete the least recently used executables until the directory holds ``max_bytes`` (and
    ``.tmp`` files older than ``STALE_TMP_S``)."""
    if max_bytes is None:
        mb = os.environ.get("MJX_WALK_EXEC_CACHE_MAX_MB")
        max_bytes = int(float(mb) * 2**20) if mb else MAX_BYTES_DEFAULT
    files = []
    for name in os.listdir(d):
        if name.endswith(".tmp"):  # left by a killed writer; an hour old: no writer is alive
            with contextlib.suppress(OSError):
                if os.stat(os.path.join(d, name)).st_mtime < time.time() - STALE_TMP_S:
                    os.unlink(os.path.join(d, name))
            continue
        if name.endswith(".exe"):
            st = os.stat(os.path.join(d, name))
            files.append((st.st_mtime, st.st_size, name))
    total, removed = sum(f[1] for f in files), []
    for _, size, name in sorted(files):
        if total <= max_bytes:
            break
        try:
            os.unlink(os.path.join(d, name))
        except OSError:
            continue
        with contextlib.suppress(OSError):
            os.unlink(os.path.join(d, name[:-4] + ".json"))
        total -= size
        removed.append(name)
    return removed
