"""The controller walks: a handful of walkers with different seeds, 10 s, no fall (CPU)."""

import numpy as np

from mjx_walk import config, engine


def test_walkers_with_different_seeds_walk_10s_without_a_fall():
    engine.enable_compilation_cache()
    cfg = config.load("configs/default.toml", [
        "scenario.walkers=4", "scenario.duration=10.0", "scenario.init_noise=0.01",
        "scenario.speed_profile=[[0.0, 0.6]]", "scenario.init_speed=0.6", "scenario.seed=11"])
    eng = engine.Engine(cfg)
    res = eng.run(eng.batch_params(cfg), cfg.scenario.duration)
    seeds = np.asarray(eng.batch_params(cfg).seed)
    assert len(set(seeds.tolist())) == 4
    for r in res.rows:
        assert not r["fell"] and not r["diverged"], r
        assert r["distance"] > 4.0  # about 0.6 m/s for 10 s
        assert r["steps"] >= 15
        assert abs(r["speed_err_mean"]) < 0.1
    # the seeds really gave different walks
    assert len({round(r["distance"], 4) for r in res.rows}) > 1


def test_paper_2ms_walks_on_the_2ms_step():
    """configs/paper_2ms.toml (2 ms physics step): 4 seeds, 12 s of the paper's start, no fall."""
    engine.enable_compilation_cache()
    cfg = config.load("configs/paper_2ms.toml", [
        "scenario.walkers=4", "scenario.duration=12.0", "scenario.init_noise=0.01", "scenario.seed=3"])
    assert cfg.sim.timestep == 0.002
    eng = engine.Engine(cfg)
    res = eng.run(eng.batch_params(cfg), cfg.scenario.duration)
    for r in res.rows:
        assert not r["fell"] and not r["diverged"], r
        assert r["distance"] > 6.5  # ~0.69 m/s after the start from 0.5 m/s
        assert r["steps"] >= 20
