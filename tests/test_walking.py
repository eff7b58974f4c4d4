"""The controllers walk (CPU, a few walkers with different seeds, a few seconds).

- ``configs/paper.toml`` (the paper's method): the gait is the paper's cycle (sensor-ended pushes,
  heel then toe support, one heel -> toe transition per step) for its first seconds, and the push,
  not the gait, sets the speed: without it the walker runs below the target, with it on target.
- ``configs/paper_legacy.toml`` (every departure on: the controller before the audit) walks 10 s.
- ``configs/paper_2ms.toml`` (the paper-faithful controller on a 2 ms step) walks 12 s.
"""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from mjx_walk import config, engine


def test_paper_faithful_gait_is_the_papers_cycle():
    engine.enable_compilation_cache()
    cfg = config.load("configs/paper.toml", [
        "scenario.walkers=4", "scenario.duration=5.0", "scenario.init_noise=0.01", "scenario.seed=100"])
    eng = engine.Engine(cfg)
    res = eng.run(eng.batch_params(cfg), cfg.scenario.duration)
    for r in res.rows:
        assert not r["fell"] and not r["diverged"], r
        assert r["steps"] >= 9
        assert r["push_end_timer"] == 0 and r["pushes"] >= 9  # every push ended by a sensor event
        # heel, then toe (rocker_offset 0.04 ramped in over the first 6 steps: measured
        # 0.34-0.35 / 0.62 / 0.025 in these 5 s; 0.35 / 0.60 / 0.03 over the 200 s; the flat foot of
        # paper_legacy.toml: about 0.01 / 0.01 / 0.98)
        assert r["ssp_heel_share"] > 0.2 and r["ssp_toe_share"] > 0.45 and r["ssp_flat_share"] < 0.08, r
        assert 0.8 <= r["heel_toe_per_step"] <= 1.2  # one transition a step (+1: the start)
        # the legs pass each other clear (leg-leg pairs' smallest distance; measured +28 ... +30 mm)
        assert r["leg_gap_min"] > 0.0, r


def test_rocker_offset_moves_the_heel_to_toe_roll_later():
    """controller.rocker_offset (0.04 rad in paper.toml, ramped in over 6 steps): the heel carries
    the foot alone for more of the single support than at 0, where the roll comes as the leg
    passes the vertical (measured over these 5 s with paper.toml's arms and step width:
    0.34-0.35 against 0.21-0.22; 0.35 against 0.18 over the 200 s scenario with those of
    2026-12-18, docs/results.md)."""
    engine.enable_compilation_cache()
    cfg = config.load("configs/paper.toml", [
        "scenario.walkers=4", "scenario.duration=5.0", "scenario.init_noise=0.01", "scenario.seed=100"])
    eng = engine.Engine(cfg)
    params = eng.batch_params(cfg)
    off = jnp.asarray([0.0, 0.0, 0.04, 0.04], jnp.float32)
    res = eng.run(params.replace(ctrl=dataclasses.replace(params.ctrl, rocker_offset=off)), cfg.scenario.duration)
    for r in res.rows:
        assert not r["fell"], r
    h0 = max(r["ssp_heel_share"] for r in res.rows[:2])
    h1 = min(r["ssp_heel_share"] for r in res.rows[2:])
    assert h0 < 0.25 and h1 > 0.3 and h1 > h0 + 0.1, (h0, h1)
    assert all(r["ssp_flat_share"] < 0.06 for r in res.rows[2:])


def test_the_push_sets_the_speed():
    """Target 0.8 m/s, from standing (the hand lets go at 3 s): two walkers with the eq. (3) push,
    two with it off (k1 = k2 = f(0) = 0). Without the push the gait settles at its own speed, well below the target; with it
    the per-step speed is on target (over 12-20 s: measured mean -0.2 %, worst step 4.5 %, law
    ratio 0.986; off: 34 % slow; eq. (3) from f(0) = 60 N winds up over the first ~10 s, so the
    window starts at 12 s: over 6-12 s the worst step was 7.6-8.5 %). (The walker of paper_legacy.toml ran at its own ~0.84 m/s with
    f(i) = 0: the push regulated nothing.)"""
    engine.enable_compilation_cache()
    cfg = config.load("configs/paper.toml", [
        "scenario.walkers=4", "scenario.duration=20.0", "scenario.init_noise=0.01", "scenario.seed=100",
        "scenario.speed_profile=[[0.0, 0.8]]", "scenario.steady_start=12.0"])
    eng = engine.Engine(cfg)
    params = eng.batch_params(cfg)
    on = jnp.asarray([1.0, 1.0, 0.0, 0.0], jnp.float32)  # walkers 2, 3: no push
    ctrl = dataclasses.replace(params.ctrl, **{k: getattr(params.ctrl, k) * on for k in ("k1", "k2", "f_init")})
    res = eng.run(params.replace(ctrl=ctrl), cfg.scenario.duration)
    for r in res.rows:
        assert not r["fell"] and r["steady_steps"] >= 10, r
        assert r["leg_gap_min"] > 0.0, r  # the legs pass clear at 0.8 m/s too (measured +7 ... +28 mm)
    for r in res.rows[:2]:  # push on: within 3 % on average, no step off by more than 8 %
        assert abs(r["speed_err_mean"]) < 0.03 and r["speed_err_max"] < 0.08, r
        assert r["push_impulse_ratio"] > 0.1  # the push is really there
        # the step-length law as the swing realizes it (docs/controller.md, "Step length"): the
        # touchdown step is L = 0.062 + 0.28 v, measured within 1 % at 0.66-0.84 m/s; here within 5 %
        v = 0.8 * (1.0 + r["speed_err_mean"])
        assert abs(r["step_length_mean"] / (0.062 + 0.28 * v) - 1.0) < 0.05, (r["step_length_mean"], v)
    for r in res.rows[2:]:  # push off: the gait's own speed, at least 10 % slow
        assert r["speed_err_mean"] < -0.10, r


def test_the_steeper_step_length_law_brakes_the_walk_at_low_speed():
    """Target 0.45 m/s from standing (the hand lets go at 3 s): two walkers with paper.toml's step-length
    law (L = 0.065 + 0.16 v) and two with configs/range.toml's (0.065 + 0.3 v, at most 0.20 m). With
    the flat law each step comes faster than the last once the hand is gone (f(i) reaches 0 and the
    0.15-0.19 m steps cannot catch the body; measured: falls at 4.4-4.7 s); the steeper law
    lengthens the steps as the walker speeds up and it walks at the target (docs/results.md,
    "Speed range from standing": 3/3 seeds at 0.4 and 0.5 m/s over 60 s, worst step <= 3.4 %)."""
    engine.enable_compilation_cache()
    cfg = config.load("configs/paper.toml", [
        "scenario.walkers=4", "scenario.duration=9.0", "scenario.init_noise=0.01", "scenario.seed=100",
        "scenario.speed_profile=[[0.0, 0.45]]", "scenario.steady_start=6.0"])
    rng = config.load("configs/range.toml", []).controller
    assert (rng.step_length_gain, rng.step_length_max) == (0.3, 0.2)
    eng = engine.Engine(cfg)
    params = eng.batch_params(cfg)
    steep = np.array([0.0, 0.0, 1.0, 1.0], np.float32)
    ctrl = dataclasses.replace(
        params.ctrl,
        step_length_gain=jnp.asarray(np.where(steep > 0, rng.step_length_gain, cfg.controller.step_length_gain), jnp.float32),
        step_length_max=jnp.asarray(np.where(steep > 0, rng.step_length_max, cfg.controller.step_length_max), jnp.float32))
    res = eng.run(params.replace(ctrl=ctrl), cfg.scenario.duration)
    for r in res.rows[:2]:  # paper.toml's law: ran away (fell, or far too fast)
        assert r["fell"] or r["speed_err_mean"] > 0.2, r
    for r in res.rows[2:]:
        assert not r["fell"] and r["steady_steps"] >= 5, r
        assert abs(r["speed_err_mean"]) < 0.05 and r["speed_err_max"] < 0.15, r


@pytest.mark.slow
def test_legacy_controller_walks_10s_without_a_fall():
    engine.enable_compilation_cache()
    cfg = config.load("configs/paper_legacy.toml", [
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
        assert r["push_timer_share"] > 0.9  # the legacy push is a 0.12 s clock
    # the seeds really gave different walks
    assert len({round(r["distance"], 4) for r in res.rows}) > 1


@pytest.mark.slow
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
        assert r["distance"] > 7.0  # ~0.69 m/s from the kick at 0.69 m/s
        assert r["steps"] >= 20
