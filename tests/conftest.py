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
