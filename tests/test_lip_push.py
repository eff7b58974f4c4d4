"""The ``lip_push`` switch (not the paper's): the push also runs through the landing impact (LIP).

On a MuJoCo state with the left leg ahead (leading) and the right one behind (trailing), one
control tick is taken in LIP and one in a pushing DSP. Off, LIP commands no push and its trailing
ankle holds the toe-support law (``lip_trail_hold``), bitwise as before the switch existed; on,
the LIP tick commands this step's f(i) and drives the trailing chain (ankle pitch, hip, waist)
with the same torques as the DSP push on the same state, and the phase machine is unchanged.
That it is off in the paper configs: tests/test_shipped.py (every "switch (not the paper's)").
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_walk.control.controller import control_step
from mjx_walk.control.params import ControllerConfig, to_params
from mjx_walk.control.state import DSP, LIP, initial_state

F_STEP = 150.0  # this step's f(i), N


@pytest.fixture(scope="module")
def scene():
    from conftest import legs_apart_state

    _, _, idx, s = legs_apart_state(5)
    step = jax.jit(lambda p, st, s: control_step(p, st, s, jnp.float32(1.0), jnp.float32(0.8), idx, 1e-3))
    return idx, s, step


def _tick(scene, phase, **switches):
    idx, s, step = scene
    cfg = dataclasses.replace(ControllerConfig(), push_sweep=1.0, push_min_time=10.0, push_max_time=10.0,
                              lip_max_time=10.0, **switches)
    # LIP just began (t_phase = t, no force peak yet), or a pushing DSP; stance 0 = left leading
    st = initial_state(F_STEP).replace(phase=jnp.int32(phase), pushing=jnp.asarray(phase == DSP),
                                       tar_push0=jnp.float32(10.0), step=jnp.int32(3),
                                       stance=jnp.int32(0), t_phase=jnp.float32(1.0),
                                       t_step=jnp.float32(1.0), lip_peak=jnp.float32(1e6))
    out, st2 = step(to_params(cfg), st, s)
    return idx, out, st2


def _trailing_chain(idx):
    return np.concatenate([[idx.ankle_pitch[1]], idx.hip[1], idx.waist])


def test_off_lip_commands_no_push_and_is_bitwise_the_default(scene):
    idx, out0, st0 = _tick(scene, LIP)
    _, out1, st1 = _tick(scene, LIP, lip_push=0.0)
    assert int(st0.phase) == LIP and float(out0.f_des) == 0.0
    np.testing.assert_array_equal(np.asarray(out0.ctrl), np.asarray(out1.ctrl))


def test_on_lip_pushes_as_dsp_does_on_the_same_state(scene):
    idx, out_lip, st_lip = _tick(scene, LIP, lip_push=1.0)
    _, out_dsp, _ = _tick(scene, DSP, lip_push=1.0)
    _, out_off, _ = _tick(scene, LIP)
    assert int(st_lip.phase) == LIP, "the switch must not move the phase machine"
    assert float(out_lip.f_des) == pytest.approx(F_STEP)
    chain = _trailing_chain(idx)
    tau_lip, tau_dsp, tau_off = (np.asarray(o.ctrl)[chain] for o in (out_lip, out_dsp, out_off))
    # the push's torques on the trailing chain are the DSP push's (the hold is replaced by it) ...
    np.testing.assert_allclose(tau_lip[:4], tau_dsp[:4], rtol=1e-5, atol=1e-4)
    # ... and differ from the unpushed LIP tick by a push of F_STEP newtons (tens of N m)
    assert np.max(np.abs(tau_lip[:4] - tau_off[:4])) > 5.0

