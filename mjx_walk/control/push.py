"""Ground push of the trailing leg, paper section V: magnitude (eq. 2-5), direction (6), torques (7-9)."""

from __future__ import annotations

import jax.numpy as jnp

G = 9.81  # m/s^2


def push_force_update(f_prev, e1, e2, k1, k2):
    """Per-step discrete PD on the push magnitude, eq. (3): f(i) = f(i-1) + (k1+k2)e(i-1) - k2 e(i-2) (N)."""
    return f_prev + (k1 + k2) * e1 - k2 * e2


def push_force_cap(phi, v, mass, leg_length):
    """Push-force cap that keeps the leading leg loaded, eq. (5) (N); phi rad, v m/s, m kg, l m."""
    return (mass * G * jnp.cos(phi / 2.0) - mass * v**2 / leg_length) / jnp.maximum(jnp.cos(phi), 0.05)


def leading_leg_force(f, phi, v, mass, leg_length):
    """Contact force along the leading leg from the balance, eq. (4): f_s (N)."""
    return mass * G * jnp.cos(phi / 2.0) - mass * v**2 / leg_length - f * jnp.cos(phi)


def push_direction(cop, torso_com):
    """Unit vector from the trailing foot's COP P to the torso's mass centre O, eq. (6)."""
    po = torso_com - cop
    return po / jnp.maximum(jnp.linalg.norm(po, axis=-1, keepdims=True), 1e-6)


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
