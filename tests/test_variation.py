"""Per-walker robot and ground variations (scenario.variation, sim.variations): each walker's MJX
model against a model the robot builder makes with the changed Table-1 values (an independent
path: MjSpec computes masses and inertias from the geoms), the slope's gravity, and the one step
of MJX dynamics both give; the config and sweep wiring."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from mujoco import mjx

from mjx_walk import config, configio, robot, sweep
from mjx_walk import engine as engine_mod

SETS = ["sim.variations=true", "scenario.walkers=1", "scenario.start=\"kick\""]


@pytest.fixture(scope="module")
def vary_engine():
    cfg = config.load(None, SETS)
    return cfg, engine_mod.Engine(cfg)


def _params(eng, cfg, **var):
    c = configio.replace_path(cfg, "scenario.variation", dataclasses.replace(cfg.scenario.variation, **var))
    return jax.tree.map(jnp.asarray, eng.params_from_config(c, 0))


VAR = dict(torso_mass_scale=1.2, leg_mass_scale=0.8, friction=0.6, leg_length_scale=1.05, slope=0.05)


def test_walker_model_carries_the_changed_robot(vary_engine):
    cfg, eng = vary_engine
    r = cfg.robot
    m = eng.walker_model(_params(eng, cfg, **VAR))
    legs = 2 * (r.thigh_mass + r.calf_mass + r.foot_mass)
    want = r.total_mass + 0.2 * r.torso_mass - 0.2 * legs  # Table 1's sum, scaled by hand
    assert math.isclose(float(np.sum(np.asarray(m.body_mass))), want, rel_tol=1e-5)
    contact = [i for i in range(eng.mj_model.ngeom)
               if eng.mj_model.geom_contype[i] or eng.mj_model.geom_conaffinity[i]]
    np.testing.assert_allclose(np.asarray(m.geom_friction)[contact, 0], 0.6, rtol=1e-6)
    th = VAR["slope"]
    np.testing.assert_allclose(np.asarray(m.opt.gravity), [0.0, -9.81 * math.sin(th), -9.81 * math.cos(th)],
                               rtol=1e-6)  # uphill toward +Y: gravity pulls back (-Y)
    nominal = eng.walker_model(_params(eng, cfg))
    np.testing.assert_allclose(np.asarray(nominal.body_mass), eng.mj_model.body_mass, rtol=1e-6)


def _soles_z(eng, d):
    m = eng.mj_model
    feet = [i for i in range(m.ngeom) if m.geom_conaffinity[i] and m.geom_size[i][0] > 0]
    return np.asarray(d.geom_xpos)[feet, 2] - m.geom_size[feet, 0]


@pytest.mark.parametrize("scale", [0.95, 1.05])
def test_longer_or_shorter_legs_start_with_the_soles_on_the_floor(vary_engine, scale):
    cfg, eng = vary_engine
    p = _params(eng, cfg, leg_length_scale=scale)
    d = jax.tree.map(lambda x: x[0], eng.init(jax.tree.map(lambda x: x[None], p)).data)
    d = mjx.forward(eng.walker_model(p), d)
    z = _soles_z(eng, d)
    assert abs(float(z.min())) < 2e-3, z  # the lowest heel/toe sphere touches the floor


def test_one_step_matches_mujoco_c_on_the_changed_robot(vary_engine):
    """One state stepped by MJX with the walker's model and by MuJoCo C with a model built from
    the changed Table-1 values and gravity tilted by hand (the reference)."""
    import mujoco

    cfg, eng = vary_engine
    p = _params(eng, cfg, **VAR)
    ref = robot.build_model(dataclasses.replace(
        cfg.robot, torso_mass=1.2 * cfg.robot.torso_mass, thigh_mass=0.8 * cfg.robot.thigh_mass,
        calf_mass=0.8 * cfg.robot.calf_mass, foot_mass=0.8 * cfg.robot.foot_mass, friction=0.6,
        thigh_length=1.05 * cfg.robot.thigh_length, calf_length=1.05 * cfg.robot.calf_length),
        cfg.sim.physics())
    th = VAR["slope"]
    ref.opt.gravity[:] = [0.0, -9.81 * math.sin(th), -9.81 * math.cos(th)]
    ref.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    d = jax.tree.map(lambda x: x[0], eng.init(jax.tree.map(lambda x: x[None], p)).data)
    # on the floor (soles 2 mm in: contacts), sliding forward (friction matters), driven by
    # random joint torques (inertia matters)
    tau = np.random.default_rng(0).uniform(-20.0, 20.0, d.ctrl.shape).astype(np.float32)
    d = d.replace(qpos=d.qpos.at[2].add(-0.002), qvel=d.qvel.at[1].set(0.3), ctrl=jnp.asarray(tau))
    fwd = jax.jit(mjx.forward)
    a = fwd(eng.walker_model(p), d)
    nominal = fwd(eng.mx, d)
    c = mujoco.MjData(ref)
    c.qpos[:], c.qvel[:], c.ctrl[:] = np.asarray(d.qpos), np.asarray(d.qvel), tau
    mujoco.mj_forward(ref, c)
    assert c.ncon >= 4  # the feet are on the floor
    err = np.abs(np.asarray(a.qacc) - c.qacc)
    scale = np.abs(c.qacc) + 1.0
    err_nominal = np.abs(np.asarray(nominal.qacc) - c.qacc)
    print(f"relative qacc error: variation {np.max(err / scale):.2e}, nominal model {np.max(err_nominal / scale):.2e}")
    assert np.max(err / scale) < 5e-3, np.max(err / scale)  # measured 4e-4 (MJX float32 vs C float64)
    assert np.max(err_nominal / scale) > 100 * np.max(err / scale)  # nominal model: 46 (measured)


def test_a_variation_needs_the_switch_and_a_sweep_or_tune_turns_it_on(tmp_path):
    with pytest.raises(configio.ConfigError, match="sim.variations"):
        config.load(None, ["scenario.variation.friction=0.5"])
    with pytest.raises(configio.ConfigError, match="friction"):
        config.load(None, ["sim.variations=true", "scenario.variation.friction=0.01"])
    with pytest.raises(configio.ConfigError, match="slope"):
        config.load(None, ["sim.variations=true", "scenario.variation.slope=0.5"])
    s = sweep.parse_spec('[[axis]]\nname = "scenario.variation.friction"\nvalues = [0.5, 0.8]\n')
    assert s.base.sim.variations and [c.scenario.variation.friction for c in s.point_cfgs] == [0.5, 0.8]
    plain = sweep.parse_spec('[[axis]]\nname = "controller.k1"\nvalues = [50.0]\n')
    assert not plain.base.sim.variations  # the program without variations stays as it was
    from mjx_walk import tune

    t = tune.parse_tune_spec('[[gain]]\nname = "controller.k1"\nmin = 10.0\nmax = 800.0\n'
                             '[[case]]\nset = { "scenario.variation.slope" = 0.03 }\n')
    assert t.base.sim.variations and t.cases[0].cfg.scenario.variation.slope == 0.03
