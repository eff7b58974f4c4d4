"""Ground push of the trailing leg, paper section V: magnitude (eq. 2-5), direction (6), torques (7-9)."""

from __future__ import annotations

import jax.numpy as jnp

from mjx_walk.control.frames import G


def push_force_update(f_prev, e1, e2, k1, k2):
    """Per-step discrete PD on the push magnitude, eq. (3): f(i) = f(i-1) + (k1+k2)e(i-1) - k2 e(i-2) (N)."""
    return f_prev + (k1 + k2) * e1 - k2 * e2


def push_force_cap(phi, v, mass, leg_length):
    """Push-force cap that keeps the leading leg loaded, eq. (5) (N); phi rad, v m/s, m kg, l m."""
    return (mass * G * jnp.cos(phi / 2.0) - mass * v**2 / leg_length) / jnp.maximum(jnp.cos(phi), 0.05)


def leading_leg_force(f, phi, v, mass, leg_length):
    """Contact force along the leading leg from the balance, eq. (4): f_s (N)."""
    return mass * G * jnp.cos(phi / 2.0) - mass * v**2 / leg_length - f * jnp.cos(phi)


def leg_angle(hip, ankle_a, ankle_b):
    """Angle between the two legs (hip -> ankle lines), rad (phi of eq. 1-5)."""
    a = ankle_a - hip
    b = ankle_b - hip
    c = jnp.dot(a, b) / jnp.maximum(jnp.linalg.norm(a) * jnp.linalg.norm(b), 1e-6)
    return jnp.arccos(jnp.clip(c, -1.0, 1.0))


def push_force_at_touchdown(f_prev, e_last, e_before, k1, k2, f_min, phi, v, mass, leg_length):
    """This step's push magnitude, eq. (3) capped by eq. (5) and floored at f_min: (f(i) N, capped bool).

    ``e_last`` = v_d(i-1) - v_a(i-1) (the step that just ended), ``e_before`` = e(i-2); ``phi`` and
    ``v`` are the leg angle (rad) and torso speed (m/s) at touchdown, the (i-1) values of eq. (5).
    """
    f = push_force_update(f_prev, e_last, e_before, k1, k2)
    cap = push_force_cap(phi, v, mass, leg_length)
    return jnp.maximum(jnp.minimum(f, cap), f_min), f > cap


def stall_push_floor(f, cap, v_apex, share, v_stall):
    """Push magnitude raised to ``share`` of the eq. (5) cap ``cap`` while the apex speed over the
    leading heel ``v_apex`` (m/s) is under ``v_stall`` (ours, ``push_stall_floor``), N; the cap
    keeps the leading leg loaded (eq. 4), so the raised push never exceeds it; share 0: f unchanged."""
    raised = jnp.maximum(f, share * jnp.maximum(cap, 0.0))
    return jnp.where((share > 0.0) & (v_apex < v_stall), raised, f)


def push_direction(cop, torso_com):
    """Unit vector from the trailing foot's COP P to the torso's mass centre O, eq. (6)."""
    po = torso_com - cop
    return po / jnp.maximum(jnp.linalg.norm(po, axis=-1, keepdims=True), 1e-6)


def lateral_cut_direction(direction, cut):
    """Push direction with the share ``cut`` in [0, 1] of its lateral (world X) part removed and
    renormalised (ours, ``push_lateral_cut``; 1: in the sagittal Y-Z plane); 0: eq. (6)'s unchanged."""
    c = jnp.clip(cut, 0.0, 1.0)
    d = jnp.asarray(direction).at[..., 0].multiply(1.0 - c)
    d = d / jnp.maximum(jnp.linalg.norm(d, axis=-1, keepdims=True), 1e-6)
    return jnp.where(c > 0.0, d, direction)


def forward_tilt_direction(direction, tilt):
    """Push direction turned forward by ``tilt`` (rad) about the world X axis, from up toward the
    walking direction +Y (ours, ``push_tilt``); a unit vector stays one; 0: unchanged (bitwise)."""
    c, s = jnp.cos(tilt), jnp.sin(tilt)
    dy = c * direction[..., 1] + s * direction[..., 2]
    dz = c * direction[..., 2] - s * direction[..., 1]
    d = jnp.stack([direction[..., 0], dy, dz], axis=-1)
    return jnp.where(tilt > 0.0, d, direction)


def push_jacobian(point, axes, anchors, signs):
    """Columns z_i x (P - anchor_i) of eq. (7) (3 x n); ``signs`` flips joints whose child is the base side."""
    cols = jnp.cross(axes, point[None, :] - anchors) * signs[:, None]
    return cols.T


def push_torques(jac, force):
    """Joint torques of the push chain, eq. (8): tau = -J^T f (N m)."""
    return -jac.T @ force


def push_angle_error(force, direction):
    """Angle between the actual ground reaction force and the desired direction, rad (Fig. 7f)."""
    fn = jnp.linalg.norm(force)
    c = jnp.dot(force, direction) / jnp.maximum(fn, 1e-6)
    return jnp.arccos(jnp.clip(c, -1.0, 1.0))
