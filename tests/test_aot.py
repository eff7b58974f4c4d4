"""Stored executables (mjx_walk.aot): a hit runs the same program without tracing; keys change
with anything the program depends on; broken files are recompiled, not trusted."""

import dataclasses
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_walk import aot


@pytest.fixture
def exec_dir(tmp_path):
    from mjx_walk import engine as engine_mod

    engine_mod.enable_compilation_cache()  # JAX's cache as in the other tests (XLA compiles shared)
    old = aot._DIR
    aot.set_dir(str(tmp_path / "exec"))
    yield str(tmp_path / "exec")
    aot.set_dir(old)


def _fn():
    def f(x, y):
        return {"s": jnp.sin(x) @ y, "n": x.shape[0] * jnp.ones(())}, x + 1.0

    return jax.jit(f, donate_argnums=(0,))


def _args(n=5):
    return jnp.arange(float(n * 3)).reshape(n, 3), jnp.ones((3, 2))


def test_round_trip_gives_the_same_results(exec_dir):
    c1, s1 = aot.compile_cached(_fn(), _args(), ("toy", 1))
    assert s1 == "miss"
    assert len([f for f in os.listdir(exec_dir) if f.endswith(".exe")]) == 1
    c2, s2 = aot.compile_cached(_fn(), _args(), ("toy", 1))
    assert s2 == "hit"
    a, b = c1(*_args()), c2(*_args())
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    # the loaded program keeps the donation of its first argument
    x, y = _args()
    c2(x, y)
    assert x.is_deleted() and not y.is_deleted()


def test_key_follows_static_parts_shapes_and_dtypes(exec_dir):
    base = aot.key(("toy", 1), _args())
    assert aot.key(("toy", 1), _args()) == base
    assert aot.key(("toy", 2), _args()) != base
    assert aot.key(("toy", 1), _args(6)) != base
    x, y = _args()
    assert aot.key(("toy", 1), (x.astype(jnp.int32), y)) != base
    assert aot.key(("toy", 1), ((x,), y)) != base  # tree structure


def test_key_follows_the_code_and_the_environment(exec_dir, monkeypatch):
    base = aot.key(("toy",), _args())
    monkeypatch.setattr(aot, "_CODE_HASH", "0" * 64)
    assert aot.key(("toy",), _args()) != base
    monkeypatch.setattr(aot, "_CODE_HASH", None)
    assert aot.key(("toy",), _args()) == base
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_math=false")
    assert aot.key(("toy",), _args()) != base


def test_broken_file_is_recompiled_and_replaced(exec_dir):
    aot.compile_cached(_fn(), _args(), ("toy", 3))
    (path,) = [os.path.join(exec_dir, f) for f in os.listdir(exec_dir) if f.endswith(".exe")]
    with open(path, "wb") as f:
        f.write(b"not an executable")
    errors = aot.stats["errors"]
    c, s = aot.compile_cached(_fn(), _args(), ("toy", 3))
    assert s == "miss" and aot.stats["errors"] == errors + 1
    assert float(c(*_args())[0]["n"]) == 5.0
    assert aot.compile_cached(_fn(), _args(), ("toy", 3))[1] == "hit"
    assert not [f for f in os.listdir(exec_dir) if f.endswith(".tmp")]


class _Planted:
    """A pickle that runs code when loaded (what a planted cache file could do)."""

    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_planted_file_is_never_unpickled(exec_dir, tmp_path):
    """A file put into the store by someone else (no valid HMAC) is recompiled over, not run."""
    import pickle

    static = ("toy", 9)
    aot.compile_cached(_fn(), _args(), static)
    (path,) = [os.path.join(exec_dir, f) for f in os.listdir(exec_dir) if f.endswith(".exe")]
    marker = tmp_path / "ran"
    with open(path, "wb") as f:
        pickle.dump(_Planted(str(marker)), f)
    errors = aot.stats["errors"]
    assert aot.compile_cached(_fn(), _args(), static)[1] == "miss"
    assert not marker.exists() and aot.stats["errors"] == errors + 1
    assert aot.compile_cached(_fn(), _args(), static)[1] == "hit"  # the rewritten file is signed
    key = os.path.join(exec_dir, aot.KEY_FILE)
    assert os.stat(key).st_mode & 0o777 == 0o600
    os.chmod(key, 0o644)  # a key others can read signs nothing: the store degrades to compiling
    try:
        assert aot.compile_cached(_fn(), _args(), static)[1] in ("miss", "unsigned")
        assert aot.compile_cached(_fn(), _args(), ("toy", 10))[1] == "unsigned"
    finally:
        os.chmod(key, 0o600)


def test_off_by_environment_variable(exec_dir, monkeypatch):
    monkeypatch.setenv("MJX_WALK_EXEC_CACHE", "0")
    assert aot.compile_cached(_fn(), _args(), ("toy", 4))[1] == "off"
    assert os.listdir(exec_dir) == []


def test_hit_does_not_trace(exec_dir):
    traced = []

    def f(x):
        traced.append(1)  # runs at trace time only
        return 2.0 * x

    aot.compile_cached(jax.jit(f), (jnp.ones(3),), ("count",))
    assert len(traced) == 1
    c, s = aot.compile_cached(jax.jit(f), (jnp.ones(3),), ("count",))
    assert s == "hit" and len(traced) == 1
    np.testing.assert_array_equal(np.asarray(c(jnp.ones(3))), 2.0 * np.ones(3))


@pytest.mark.slow
def test_fresh_process_loads_the_stored_walker(tmp_path):
    """What a user's rerun does: a second process loads the init and segment programs whole and
    reaches the same state as the process that compiled them."""
    from mjx_walk import bench

    cache = str(tmp_path / "cache")
    first = bench.warm_start_seconds(None, [], 2, cache_dir=cache)
    second = bench.warm_start_seconds(None, [], 2, cache_dir=cache)
    assert first["exec_cache"] == {"init": "miss", "segment": "miss"}
    assert second["exec_cache"] == {"init": "hit", "segment": "hit"}
    assert second["qpos_sha256"] == first["qpos_sha256"]
    parts = ("import_s", "engine_s", "params_s", "load_or_compile_s", "first_tick_s")
    for r in (first, second):
        assert all(r[k] >= 0 for k in parts)
        assert sum(r[k] for k in parts) <= r["total_s"] + 1e-3
    # loading is cheaper than tracing, lowering and compiling
    assert second["load_or_compile_s"] < first["load_or_compile_s"]
    stored = os.listdir(os.path.join(cache, "exec"))  # one cache root: <root>/exec beside <root>/jax
    assert sorted(f[-4:] for f in stored if f != aot.KEY_FILE) == [".exe", ".exe", "json", "json"]
    assert os.path.isdir(os.path.join(cache, "jax"))
    assert not os.path.exists(cache + "-exec")


def test_miss_reason_names_what_differs(exec_dir):
    """A compile says why: the part of the key in which the nearest stored program differs."""
    static = {"sim": "a", "walkers": 4, "recorded walkers": 0}
    assert aot.miss_reason(static) == "nothing stored yet"
    aot.compile_cached(_fn(), _args(), static)
    assert aot.miss_reason(static) is None  # stored: it will be loaded
    assert aot.miss_reason({**static, "walkers": 8}) == "new batch size (8)"
    assert aot.miss_reason({**static, "sim": "b"}) == "new [sim]"
    assert aot.miss_reason({**static, "sim": "b", "recorded walkers": 1}) == "new [sim], recording (1)"


def test_engine_keys_follow_the_model(small_cfg):
    from mjx_walk import engine as engine_mod

    e1 = engine_mod.Engine(small_cfg)
    assert engine_mod.Engine(small_cfg)._static == e1._static
    cfg2 = dataclasses.replace(small_cfg, sim=dataclasses.replace(
        small_cfg.sim, iterations=small_cfg.sim.iterations + 1))
    assert engine_mod.Engine(cfg2)._static != e1._static
    cfg3 = dataclasses.replace(small_cfg, robot=dataclasses.replace(
        small_cfg.robot, armature_leg=small_cfg.robot.armature_leg + 0.01))
    assert engine_mod.Engine(cfg3)._static != e1._static


def test_trim_keeps_the_recently_used(exec_dir):
    for i, t in enumerate((100, 300, 200)):
        path = os.path.join(exec_dir, f"{i}.exe")
        with open(path, "wb") as f:
            f.write(b"x" * 1000)
        os.utime(path, (t, t))
    assert aot.trim(exec_dir, max_bytes=2500) == ["0.exe"]  # the oldest use goes first
    assert aot.trim(exec_dir, max_bytes=1000) == ["2.exe"]
    assert sorted(os.listdir(exec_dir)) == ["1.exe"]
