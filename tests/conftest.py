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
