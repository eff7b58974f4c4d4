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
