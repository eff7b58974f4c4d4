"""The manual start's hand (mjx_walk/hand.py): its force law, through MuJoCo's own dynamics, and in a rollout."""

import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from mjx_walk import config, configio, hand

# release, fade, ramp, gain, lateral gain, force cap: paper.toml's hand
PAPER = dict(release=3.0, fade=1.0, ramp=0.3, gain=3.0, lateral_gain=30.0, force_max=60.0)


def _force(t, vel, v_target=0.69, start_time=0.5, mass=30.0, **kw):
    h = {**PAPER, **kw}
    return np.asarray(hand.hand_force(jnp.float32(t), jnp.asarray(vel, jnp.float32), v_target, start_time,
                                      h["release"], h["fade"], h["ramp"], h["gain"], h["lateral_gain"],
                                      h["force_max"], mass))


def test_no_hand_is_exactly_zero_and_the_hand_lets_go():
    rng = np.random.default_rng(0)
    for _ in range(50):
        t, vel = rng.uniform(0, 10), rng.normal(0, 1, 3)
        assert not np.any(_force(t, vel, release=-1.0)), "release < 0: no hand"
        assert not np.any(_force(3.0 + rng.uniform(0, 5), vel)), "after the release"


def test_the_cap_bounds_the_force_and_keeps_its_direction():
    rng = np.random.default_rng(1)
    for _ in range(200):
        vel = rng.normal(0, 1.0, 3)
        f = _force(1.0, vel)
        uncapped = _force(1.0, vel, force_max=1e9)
        assert np.linalg.norm(f) <= 60.0 * (1 + 1e-5)
        assert f[2] == 0.0
        # parallel to the uncapped force, and equal to it when that is under the cap
        assert np.allclose(np.cross(f, uncapped), 0.0, atol=1e-3 * np.linalg.norm(uncapped))
        if np.linalg.norm(uncapped) < 60.0:
            np.testing.assert_allclose(f, uncapped, rtol=1e-6)


def test_reference_speed_ramps_from_the_start_command_and_the_fade_is_linear():
    # the reference: 0 before the start, half way at start + ramp / 2, the target from start + ramp
    vr = lambda t: float(hand.hand_reference_speed(t, 0.5, 0.3, 0.69))
    assert vr(0.2) == 0.0 and vr(0.5) == 0.0
    assert vr(0.65) == pytest.approx(0.345, rel=1e-6) and vr(0.8) == pytest.approx(0.69) and vr(50.0) == pytest.approx(0.69)
    # the fade: at rest (forward force = m k v_ref, uncapped) the force falls linearly over the last second
    full = _force(1.5, [0, 0, 0], force_max=1e9)[1]
    assert full == pytest.approx(30.0 * 3.0 * 0.69, rel=1e-5)
    for t, share in ((2.0, 1.0), (2.25, 0.75), (2.5, 0.5), (2.9, 0.1)):
        assert _force(t, [0, 0, 0], force_max=1e9)[1] == pytest.approx(share * full, rel=1e-4)


def test_a_body_held_by_the_hand_follows_the_servo_through_mujoco():
    """Through MuJoCo's own dynamics: a 30 kg sliding block held by the hand (uncapped, no fade)
    reaches v_ref (1 - (1 - k dt)^n) forward after n steps of dt (-> 1 - exp(-k t)), and its lateral
    speed decays as (1 - k_lat dt)^n: the force acts through one step's explicit update."""
    m = mujoco.MjModel.from_xml_string("""<mujoco><option timestep="0.001" gravity="0 0 0"/>
      <worldbody><body name="b"><joint type="slide" axis="1 0 0"/><joint type="slide" axis="0 1 0"/>
      <geom type="box" size=".1 .1 .1" mass="30"/></body></worldbody></mujoco>""")
    d = mujoco.MjData(m)
    d.qvel[:] = [0.4, 0.0]  # lateral 0.4 m/s
    k, k_lat, v_ref = 3.0, 5.0, 0.69
    f = jax.jit(lambda t, v: hand.hand_force(t, v, v_ref, -1.0, 100.0, 1.0, 1e-3, k, k_lat, 1e6, 30.0))
    for _ in range(1000):  # 1 s
        d.xfrc_applied[1, :3] = np.asarray(f(jnp.float32(d.time), jnp.asarray([d.qvel[0], d.qvel[1], 0.0], jnp.float32)))
        mujoco.mj_step(m, d)
    n, dt = 1000, m.opt.timestep
    assert d.qvel[1] == pytest.approx(v_ref * (1 - (1 - k * dt) ** n), rel=1e-4)
    assert d.qvel[0] == pytest.approx(0.4 * (1 - k_lat * dt) ** n, rel=1e-3)
    assert d.qvel[1] == pytest.approx(v_ref * (1 - math.exp(-k * 1.0)), rel=5e-3)


@pytest.mark.parametrize("key,value", [("gain", -1.0), ("fade", 0.0), ("ramp", -0.1), ("force_max", -5.0),
                                       ("lateral_gain", float("inf"))])
def test_a_bad_hand_is_refused_with_its_key(key, value):
    with pytest.raises(configio.ConfigError, match=f"scenario.hand|{key}"):
        config.load("configs/paper.toml", [f"scenario.hand.{key}={value}"])
