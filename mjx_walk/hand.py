"""The manual start's hand: an external guiding force on the torso (the paper's "manual start", VII).

The paper's 200 s walk begins with "the manual start phase. The robot accelerates from standstill
to 0.69 m/s" and says nothing of how; a robot started by hand is held by someone who walks it up
to speed and lets go. This module is that person, as a force on the torso's mass centre (world
frame, X lateral, Y forward): a velocity servo toward a reference speed that rises from 0 at the
start command (``controller.start_time``) to the target over ``ramp``, damping the lateral speed,
capped in magnitude, faded out before ``release`` and zero afterwards. The controller is not told
of it: from the release on, the walk is the paper's laws alone. It is scenario, not controller:
``scenario.hand`` (config.HandConfig); off (``release < 0``) it is exactly zero.
"""

from __future__ import annotations

import jax.numpy as jnp


def hand_reference_speed(t, start_time, ramp, v_target):
    """The hand's forward reference speed: 0 until the start, then linear up to the target over ``ramp`` s (m/s)."""
    return v_target * jnp.clip((t - start_time) / jnp.maximum(ramp, 1e-3), 0.0, 1.0)


def hand_force(t, torso_vel, v_target, start_time, release, fade, ramp, gain, lateral_gain, force_max, mass):
    """Hand force on the torso (N, world (3,)): mass x gain x speed error, capped at ``force_max``, faded to 0 at ``release``.

    ``torso_vel``: the torso mass centre's velocity (m/s, world); ``gain``, ``lateral_gain``: 1/s
    (force per kg of robot per m/s); ``fade``: s over which the force falls linearly to 0 before
    ``release`` (s; < 0: no hand).
    """
    v_ref = hand_reference_speed(t, start_time, ramp, v_target)
    f = mass * jnp.stack([-lateral_gain * torso_vel[0], gain * (v_ref - torso_vel[1]), 0.0])
    norm = jnp.linalg.norm(f)
    f = f * jnp.minimum(1.0, force_max / jnp.maximum(norm, 1e-9))
    on = jnp.clip((release - t) / jnp.maximum(fade, 1e-3), 0.0, 1.0) * (release >= 0)
    return f * on
