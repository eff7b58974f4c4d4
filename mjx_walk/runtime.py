"""Process set-up, done once by the entry point (:func:`setup`, from ``mjx_walk.cli.main``): quiet
imports, XLA flags, where native (C++) log lines go, and the caches under one root, which the
first :class:`~mjx_walk.engine.Engine` of the process turns on (:func:`engine_started`). Nothing
here imports JAX or MuJoCo at module import time, so ``mjx-walk --help`` stays fast.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import sys
import time

LOG_FILES_KEPT = 20  # native logs kept under <cache root>/logs, newest first
# <cache root>/jax (JAX's own compilation cache) is trimmed to this at start-up, least recently
# used entries first ($MJX_WALK_JAX_CACHE_MAX_MB). JAX bounds the folder itself only with the
# `filelock` package, which this project does not depend on; its entries are ~10 kB to ~10 MB.
JAX_CACHE_MAX_BYTES_DEFAULT = 1 << 30


def cache_root() -> str:
    """The one folder the engine stores anything in: ``$MJX_WALK_CACHE``, else
    ``$XDG_CACHE_HOME/mjx_walk`` (``~/.cache/mjx_walk``). Inside: ``jax/`` (JAX's compilation
    cache), ``exec/`` (whole compiled programs, ``mjx_walk.aot``), ``logs/`` (native log lines)."""
    return os.path.abspath(os.environ.get("MJX_WALK_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "mjx_walk"))


_CACHES_WANTED = False  # set by setup(): the first engine turns the caches on


def setup(verbose: bool = False, console: bool = True) -> str | None:
    """The process set-up of a command (call once, before JAX starts): quiet Python logs, the GPU's
    XLA flags, native log lines to a file under ``<cache root>/logs`` (``console`` and not
    ``verbose``; its path is returned, None otherwise), and the caches for the first engine."""
    global _CACHES_WANTED
    quiet_python_logs()
    xla_gpu_defaults()
    _CACHES_WANTED = True
    if not console or verbose:
        return None
    try:
        log = native_log_path()
        divert_native_stderr(log)
    except OSError:
        return None
    return log


def engine_started() -> None:
    """Called by each new engine: turns on the caches the set-up asked for (once per process)."""
    global _CACHES_WANTED
    if _CACHES_WANTED:
        _CACHES_WANTED = False
        enable_compilation_cache()


def enable_compilation_cache(root: str | None = None) -> str:
    """JAX's persistent compilation cache in ``root/jax`` and the program store in ``root/exec``."""
    import jax

    from mjx_walk import aot

    root = os.path.abspath(root or cache_root())
    if jax.distributed.is_initialized():
        # Processes joined by jax.distributed: an executable loaded from either cache (written by
        # another process, or by this one in another run) may be bound to other devices (seen on
        # the CPU: "CopyArrays only supports destination device list of the same size"). Each
        # process compiles its own programs in memory.
        aot.set_dir(None)
        return root
    path = os.path.join(root, "jax")
    try:
        os.makedirs(path, exist_ok=True)
        if not os.access(path, os.W_OK):
            raise PermissionError(path)
    except OSError as e:  # a file in the way, a read-only place: compile in memory, say so once
        import sys

        print(f"mjx-walk: warning: cache folder {root} is not usable ({e.__class__.__name__}); "
              f"compiling in memory (set MJX_WALK_CACHE to a writable folder)", file=sys.stderr)
        aot.set_dir(None)
        return root
    with contextlib.suppress(OSError):
        trim_jax_cache(path)
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
    aot.set_dir(os.path.join(root, "exec"))
    return root


def trim_jax_cache(path: str, max_bytes: int | None = None) -> list[str]:
    """Delete JAX cache entries (``<key>-cache`` with its ``<key>-atime``), least recently used
    first, until ``path`` holds at most ``max_bytes``; returns the keys removed.

    Last use: the newest of the entry's files' access and modification times (JAX rewrites
    ``-atime`` on a hit only when it bounds the cache itself; the access time is the kernel's,
    at worst a day stale under ``relatime``).
    """
    if max_bytes is None:
        mb = os.environ.get("MJX_WALK_JAX_CACHE_MAX_MB")
        max_bytes = int(float(mb) * 2**20) if mb else JAX_CACHE_MAX_BYTES_DEFAULT
    entries: dict[str, list] = {}  # key -> [last use, bytes, files]
    for name in os.listdir(path):
        key = name.removesuffix("-cache").removesuffix("-atime")
        if key == name:
            continue  # not an entry (JAX's .lockfile, anything else)
        try:
            st = os.stat(os.path.join(path, name))
        except OSError:
            continue
        e = entries.setdefault(key, [0.0, 0, []])
        e[0] = max(e[0], st.st_atime, st.st_mtime)
        e[1] += st.st_size
        e[2].append(name)
    total, removed = sum(e[1] for e in entries.values()), []
    for key, (_, size, names) in sorted(entries.items(), key=lambda kv: kv[1][0]):
        if total <= max_bytes:
            break
        for name in sorted(names):  # "-atime" before "-cache": never an entry without its time
            with contextlib.suppress(OSError):
                os.unlink(os.path.join(path, name))
        total -= size
        removed.append(key)
    return removed


def quiet_python_logs() -> None:
    """MJX logs (and prints) when NVIDIA Warp is absent; TensorFlow-style C++ logs to errors only."""
    logging.getLogger().setLevel(logging.ERROR)
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")


@contextlib.contextmanager
def quiet_stdout():
    """Swallow what an import prints to stdout (mujoco.mjx: "Failed to import warp")."""
    with contextlib.redirect_stdout(io.StringIO()):
        yield


def xla_gpu_defaults() -> str:
    """XLA flags for the GPU unless the user set them: the autotuner off, which compiles in
    seconds rather than minutes at the same speed (docs/benchmarks.md, "Measurements behind code
    choices"). ``XLA_FLAGS=--xla_gpu_autotune_level=4`` gets XLA's default back. No effect on CPUs.
    """
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_gpu_autotune_level" not in flags:
        flags = (flags + " --xla_gpu_autotune_level=0").strip()
        os.environ["XLA_FLAGS"] = flags
    return flags


def native_log_path() -> str:
    """A new file under ``<cache root>/logs`` for this process's native log lines."""
    d = os.path.join(cache_root(), "logs")
    os.makedirs(d, exist_ok=True)
    old = sorted((f for f in os.listdir(d) if f.endswith(".log")), reverse=True)
    for f in old[LOG_FILES_KEPT - 1:]:
        with contextlib.suppress(OSError):
            os.unlink(os.path.join(d, f))
    return os.path.join(d, time.strftime("%Y%m%d-%H%M%S") + f"-{os.getpid()}.log")


def divert_native_stderr(path: str) -> None:
    """Send what C++ code writes to file descriptor 2 (XLA's "Very slow compile?" banner, absl
    warnings) to ``path``; Python's ``sys.stderr`` keeps writing to the terminal.

    For the console script only (it changes the process's fd 2 for good).
    """
    sys.stderr.flush()
    term = os.dup(2)
    log = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    os.dup2(log, 2)
    os.close(log)
    sys.stderr = io.TextIOWrapper(os.fdopen(term, "wb", buffering=0), encoding="utf-8",
                                  errors="backslashreplace", line_buffering=True, write_through=True)
