"""sim.impl = "warp": MuJoCo Warp behind MJX, optional (warp-lang is not a dependency).

Without warp-lang the engine refuses the setting with the install line (what CI checks); with it
(`pip install 'mujoco-mjx[warp]'`), a short walk on the CPU is compared with the JAX backend's
from the same seeds and gains.
"""

import numpy as np
import pytest

from mjx_walk import config, engine
from mjx_walk.errors import UserError
from mujoco.mjx import warp as mjxw


def _cfg(impl, walkers=2):
    return config.load("configs/paper.toml", [f'sim.impl="{impl}"', f"scenario.walkers={walkers}",
                                              "scenario.init_noise=0.01"])


def test_warp_with_variations_is_refused():
    with pytest.raises(ValueError, match="sim.variations"):
        config.load("configs/paper.toml", ['sim.impl="warp"', "sim.variations=true"])


@pytest.mark.skipif(mjxw.WARP_INSTALLED, reason="warp-lang is installed here")
def test_warp_without_warp_lang_is_refused_with_the_install_line():
    with pytest.raises(RuntimeError, match=r"mujoco-mjx\[warp\]"):
        engine.Engine(_cfg("warp"))


@pytest.mark.skipif(not mjxw.WARP_INSTALLED, reason="warp-lang not installed (optional)")
@pytest.mark.skipif(not mjxw.WARP_INSTALLED, reason="warp-lang not installed (optional)")
def test_warp_on_several_devices_is_refused():
    with pytest.raises(UserError, match="one device"):
        engine.Engine(_cfg("warp"), devices=2)


@pytest.mark.skipif(not mjxw.WARP_INSTALLED, reason="warp-lang not installed (optional)")
def test_warp_walk_matches_jax_for_a_short_time():
    """0.3 s from the kick, 16 walkers: the same foot forces at the start and the same motion
    within float32 and solver differences (the two backends' contact and solver code differ).
    16 walkers, since MuJoCo Warp's contact buffer is one for the whole batch: sized for 2
    walkers' worth, the walkers past it had no floor (seen: 5 of 16 down within 1 s)."""
    runs = {}
    for impl in ("jax", "warp"):
        eng = engine.Engine(_cfg(impl, walkers=16))
        p = eng.batch_params(eng.cfg)
        s0 = eng.init(p)
        res = eng.run(p, 0.3)
        runs[impl] = (s0, res)
    (s0j, rj), (s0w, rw) = runs["jax"], runs["warp"]
    np.testing.assert_allclose(np.asarray(s0w.data.qpos), np.asarray(s0j.data.qpos), atol=1e-6)
    qj, qw = np.asarray(rj.state.data.qpos), np.asarray(rw.state.data.qpos)
    base = np.abs(qw[:, :3] - qj[:, :3]).max(axis=1)  # per walker, m
    joints = np.abs(qw[:, 7:] - qj[:, 7:]).max(axis=1)  # per walker, rad (the swing leg's)
    assert np.median(base) < 2e-3 and base.max() < 1e-2  # seen: median 0.8 mm, worst 5.6 mm (sideways)
    assert np.abs(qw[:, 2] - qj[:, 2]).max() < 2e-3  # the base height, m (0.1 mm seen; no floor: ~0.4 m)
    assert np.median(joints) < 0.02 and joints.max() < 0.15  # seen: median 0.007, worst 0.107 (one walker)
    assert all(not r["fell"] for r in rw.rows)
    assert all(np.isnan(r["leg_gap_min"]) for r in rw.rows)  # not read on Warp, not a made-up 1 m


@pytest.mark.skipif(not mjxw.WARP_INSTALLED, reason="warp-lang not installed (optional)")
def test_warp_physics_alone_matches_jax():
    """`mjx-walk bench`'s physics-only program on Warp: 8 worlds held by the trivial joint law for
    0.1 s stay where the JAX backend's do (the batch's one contact buffer sized for all 8)."""
    from mjx_walk import bench, robot

    cfg = config.load("configs/paper.toml", [])
    m = robot.build_model(cfg.robot, cfg.sim.physics())
    q = robot.standing_qpos(cfg.robot)
    out = {}
    for impl in ("jax", "warp"):
        fn, init = bench.physics_only_fn(m, 100, q, impl=impl)
        out[impl] = np.asarray(fn(init(8)).qpos)
    assert np.abs(out["warp"] - out["jax"]).max() < 2e-3  # m / rad
    assert np.all(out["warp"][:, 2] > 0.7)  # standing, not through the floor (0.75 m)
