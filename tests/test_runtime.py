"""Process set-up: one cache root, native stderr diverted to a log, no heavy imports."""

import os
import subprocess
import sys

from mjx_walk import runtime


def test_cache_root_holds_everything(tmp_path, monkeypatch):
    monkeypatch.setenv("MJX_WALK_CACHE", str(tmp_path / "x" / "mjx"))
    assert runtime.cache_root() == str(tmp_path / "x" / "mjx")
    monkeypatch.delenv("MJX_WALK_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert runtime.cache_root() == str(tmp_path / "xdg" / "mjx_walk")
    log = runtime.native_log_path()
    assert log.startswith(str(tmp_path / "xdg" / "mjx_walk" / "logs") + os.sep)


def test_native_stderr_goes_to_the_log_python_stderr_to_the_terminal(tmp_path):
    log = tmp_path / "native.log"
    code = ("import os, sys; from mjx_walk import runtime; runtime.divert_native_stderr(sys.argv[1]); "
            "os.write(2, b'from C++\\n'); print('from python', file=sys.stderr)")
    r = subprocess.run([sys.executable, "-c", code, str(log)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stderr == "from python\n"
    assert log.read_text() == "from C++\n"


def test_old_logs_are_trimmed(tmp_path, monkeypatch):
    monkeypatch.setenv("MJX_WALK_CACHE", str(tmp_path))
    d = tmp_path / "logs"
    d.mkdir()
    for i in range(runtime.LOG_FILES_KEPT + 5):
        (d / f"2026{i:04d}.log").write_text("x")
    runtime.native_log_path()
    left = sorted(os.listdir(d))
    assert len(left) == runtime.LOG_FILES_KEPT - 1  # room for the new one
    assert left[-1] == f"2026{runtime.LOG_FILES_KEPT + 4:04d}.log"  # the newest kept


def test_importing_runtime_imports_neither_jax_nor_mujoco():
    code = "import sys; import mjx_walk.runtime, mjx_walk.progress, mjx_walk.cli; print('jax' in sys.modules, 'mujoco' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.stdout.split() == ["False", "False"], r.stderr


def test_unusable_cache_folder_warns_and_runs_in_memory(tmp_path, monkeypatch, capsys):
    """MJX_WALK_CACHE naming a file: one warning, no store, no traceback."""
    from mjx_walk import aot

    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    old = aot._DIR
    try:
        runtime.enable_compilation_cache(str(blocker))
        assert aot.get_dir() is None
        assert "is not usable" in capsys.readouterr().err
    finally:
        aot.set_dir(old)


def _entry(d, key, size, t, atime=True):
    for suffix, n in (("-cache", size), ("-atime", 8)) if atime else (("-cache", size),):
        p = d / f"{key}{suffix}"
        p.write_bytes(b"x" * n)
        os.utime(p, (t, t))


def test_jax_cache_is_trimmed_least_recently_used_first(tmp_path):
    d = tmp_path / "jax"
    d.mkdir()
    _entry(d, "jit_a-1", 1000, 100)
    _entry(d, "jit_b-2", 1000, 300, atime=False)
    _entry(d, "jit_c-3", 1000, 200)
    (d / ".lockfile").write_text("")  # not an entry: never counted or removed
    assert runtime.trim_jax_cache(str(d), max_bytes=2100) == ["jit_a-1"]
    assert runtime.trim_jax_cache(str(d), max_bytes=1000) == ["jit_c-3"]
    assert sorted(os.listdir(d)) == [".lockfile", "jit_b-2-cache"]
    assert runtime.trim_jax_cache(str(d), max_bytes=1000) == []


def test_enable_compilation_cache_bounds_both_cache_folders(tmp_path, monkeypatch):
    """At start-up <root>/jax is trimmed to $MJX_WALK_JAX_CACHE_MAX_MB and <root>/exec to
    $MJX_WALK_EXEC_CACHE_MAX_MB (an hour-old .tmp there goes too); JAX's settings untouched here."""
    import jax

    from mjx_walk import aot

    jax_dir, exec_dir = tmp_path / "jax", tmp_path / "exec"
    jax_dir.mkdir()
    exec_dir.mkdir()
    for i in range(4):
        _entry(jax_dir, f"jit_f-{i}", 2**20, 100 + i)
        p = exec_dir / f"{i}.exe"
        p.write_bytes(b"x" * 2**20)
        os.utime(p, (100 + i, 100 + i))
    stale, fresh = exec_dir / "old.tmp", exec_dir / "new.tmp"
    stale.write_bytes(b"x")
    os.utime(stale, (100, 100))
    fresh.write_bytes(b"x")
    monkeypatch.setenv("MJX_WALK_JAX_CACHE_MAX_MB", "2.5")
    monkeypatch.setenv("MJX_WALK_EXEC_CACHE_MAX_MB", "1.5")
    monkeypatch.setattr(jax.config, "update", lambda *a: None)  # keep this session's JAX cache
    old = aot._DIR
    try:
        runtime.enable_compilation_cache(str(tmp_path))
    finally:
        aot._DIR = old  # not set_dir: that would trim the real store to this test's bound
    assert sorted(f for f in os.listdir(jax_dir) if f.endswith("-cache")) == ["jit_f-2-cache", "jit_f-3-cache"]
    assert sorted(os.listdir(exec_dir)) == ["3.exe", "new.tmp"]


def test_setup_once_then_the_first_engine_turns_the_caches_on(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(runtime, "enable_compilation_cache", lambda root=None: calls.append(root))
    monkeypatch.delenv("XLA_FLAGS", raising=False)
    monkeypatch.setattr(runtime, "_CACHES_WANTED", False)
    runtime.engine_started()
    assert calls == []  # no set-up (a library user, a test): the engine leaves the caches alone
    assert runtime.setup(console=False) is None  # not the console script: no log file
    assert "--xla_gpu_autotune_level=0" in os.environ["XLA_FLAGS"]
    runtime.engine_started()
    runtime.engine_started()
    assert calls == [None]  # once per process, at the first engine
    monkeypatch.setenv("MJX_WALK_CACHE", str(tmp_path))
    code = ("import os, sys; from mjx_walk import runtime; log = runtime.setup(); "
            "os.write(2, b'native\\n'); print(log)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                       env=dict(os.environ, MJX_WALK_CACHE=str(tmp_path)))
    assert r.returncode == 0, r.stderr
    log = r.stdout.strip()
    assert log.startswith(str(tmp_path / "logs")) and open(log).read() == "native\n"
    r = subprocess.run([sys.executable, "-c", code.replace("runtime.setup()", "runtime.setup(verbose=True)")],
                       capture_output=True, text=True, timeout=60, env=dict(os.environ, MJX_WALK_CACHE=str(tmp_path)))
    assert r.stdout.strip() == "None" and r.stderr == "native\n"
