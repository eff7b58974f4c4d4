"""Shared fixtures: one small engine per test session (compiles once; persistent cache on)."""

import logging

import pytest

logging.getLogger().setLevel(logging.ERROR)


@pytest.fixture(scope="session")
def small_cfg():
    from mjx_walk import config

    return config.load(None, ["scenario.walkers=3", "scenario.duration=0.3", "scenario.init_noise=0.02"])


@pytest.fixture(scope="session")
def engine(small_cfg):
    from mjx_walk import engine as engine_mod

    engine_mod.enable_compilation_cache()
    return engine_mod.Engine(small_cfg)


@pytest.fixture(scope="session")
def recorded_walk():
    """The paper config's first 4 s, 3 walkers with the first 2 recorded at every control tick:
    (cfg, engine, RunResult). One rollout serves test_metrics and test_ledger."""
    from mjx_walk import config, engine as engine_mod

    engine_mod.enable_compilation_cache()
    cfg = config.load("configs/paper.toml", ["scenario.walkers=3", "scenario.duration=4.0",
                                              "scenario.steady_start=1.0", "scenario.init_noise=0.01"])
    eng = engine_mod.Engine(cfg)
    res = eng.run(eng.batch_params(cfg), 4.0, record=2, record_hz=1000.0)
    return cfg, eng, res


@pytest.fixture
def sweep_rows():
    """Four synthetic sweep rows (walker, seed, one swept gain, two metrics), for choosing rows."""
    return [
        {"walker": 0, "seed": 10, "controller.k1": 10.0, "fell": True, "speed_err_rms": float("nan")},
        {"walker": 1, "seed": 11, "controller.k1": 20.0, "fell": False, "speed_err_rms": 0.05},
        {"walker": 2, "seed": 12, "controller.k1": 30.0, "fell": False, "speed_err_rms": 0.02},
        {"walker": 3, "seed": 13, "controller.k1": 40.0, "fell": True, "speed_err_rms": 0.01},
    ]


@pytest.fixture(scope="session")
def load_script():
    """``load_script("name")``: the module scripts/name.py, imported from its file (scripts/ is no package)."""
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]

    def load(name):
        spec = importlib.util.spec_from_file_location(name, root / "scripts" / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    return load


@pytest.fixture(scope="session")
def parquet_cols():
    """``parquet_cols(dir)``: a sweep dir's rows as {column: list}, read straight from its
    chunks/*.parquet with pyarrow (an independent reader for checking scripts against the rows)."""
    import glob

    import pyarrow.parquet as pq

    def read(d):
        cols = {}
        for f in sorted(glob.glob(str(d / "chunks" / "*.parquet"))):
            for k, v in pq.read_table(f).to_pydict().items():
                cols.setdefault(k, []).extend(v)
        return cols

    return read


def legs_apart_state(seed: int, pelvis_quat=None):
    """A MuJoCo state of the default robot with the left leg ahead (leading, hip +0.25 rad) and the
    right behind (-0.25 rad), joints jittered by N(0, 0.02) rad, optionally a tilted pelvis:
    (m, d, idx, sensors) with the controller's sensor read on MJX's JAX backend."""
    import jax
    import mujoco
    import numpy as np
    from mujoco import mjx

    from mjx_walk import robot
    from mjx_walk.sensors import build_index, read_sensors

    m = robot.build_model(robot.RobotParams(), robot.PhysicsParams(self_collision=False))
    idx = build_index(m)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    rng = np.random.default_rng(seed)
    d.qpos[idx.joint_qadr] += rng.normal(0, 0.02, len(idx.joint_qadr))
    d.qpos[idx.joint_qadr[idx.hip[0, 2]]] += 0.25
    d.qpos[idx.joint_qadr[idx.hip[1, 2]]] -= 0.25
    if pelvis_quat is not None:
        d.qpos[3:7] = np.asarray(pelvis_quat, float) / np.linalg.norm(pelvis_quat)
    mujoco.mj_forward(m, d)
    mx = mjx.put_model(m, impl="jax")
    dx = mjx.put_data(m, d, impl="jax")
    return m, d, idx, jax.jit(lambda dx: read_sensors(idx, mx, dx))(dx)
