"""sim.impl = "warp": MuJoCo Warp behind MJX, optional (warp-lang is not a dependency).

Without warp-lang the engine refuses the setting with the install line (what CI checks); with it
(`pip install 'mujoco-mjx[warp]'`), a short walk on the CPU is compared with the JAX backend's
from the same seeds and gains.
"""

import numpy as np
import pytest

from mjx_walk import config, engine
from mujoco.mjx import warp as mjxw


def _cfg(impl):
    return config.load("configs/paper.toml", [f'sim.impl="{impl}"', "scenario.walkers=2",
                                              "scenario.init_noise=0.01"])


def test_warp_with_variations_is_refused():
    with pytest.raises(ValueError, match="sim.variations"):
        config.load("configs/paper.toml", ['sim.impl="warp"', "sim.variations=true"])


@pytest.mark.skipif(mjxw.WARP_INSTALLED, reason="warp-lang is installed here")
def test_warp_without_warp_lang_is_refused_with_the_install_line():
    with pytest.raises(RuntimeError, match=r"mujoco-mjx\[warp\]"):
        engine.Engine(_cfg("warp"))


@pytest.mark.skipif(not mjxw.WARP_INSTALLED, reason="warp-lang not installed (optional)")
def test_warp_walk_matches_jax_for_a_short_time():
    """0.3 s from the kick, 2 walkers: the same foot forces at the start and the same motion
    within float32 and solver differences (the two backends' contact and solver code differ)."""
    runs = {}
    for impl in ("jax", "warp"):
        eng = engine.Engine(_cfg(impl))
        p = eng.batch_params(eng.cfg)
        s0 = eng.init(p)
        res = eng.run(p, 0.3)
        runs[impl] = (s0, res)
    (s0j, rj), (s0w, rw) = runs["jax"], runs["warp"]
    np.testing.assert_allclose(np.asarray(s0w.data.qpos), np.asarray(s0j.data.qpos), atol=1e-6)
    qj, qw = np.asarray(rj.state.data.qpos), np.asarray(rw.state.data.qpos)
    assert np.abs(qw[:, :3] - qj[:, :3]).max() < 5e-3  # the base, m (1.3 mm seen)
    assert np.abs(qw[:, 7:] - qj[:, 7:]).max() < 0.05  # the joints, rad (0.016 seen, the swing leg)
    assert all(not r["fell"] for r in rw.rows)
    assert all(np.isnan(r["leg_gap_min"]) for r in rw.rows)  # not read on Warp, not a made-up 1 m
