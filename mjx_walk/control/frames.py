"""Rotations of the paper's section VI: Euler angles (eq. 10) and the angle-axis error (eq. 11-13).

The planning coordinate system (PCS) has Y along the walking direction, Z up, X = Y x Z (to
the robot's right). With straight walking along world +Y the PCS axes are parallel to the
world's, its origin at the torso's mass centre; vectors here are in PCS axes.
"""

from __future__ import annotations

import jax.numpy as jnp

G = 9.81  # gravitational acceleration, m/s^2: MuJoCo's default, which the robot model keeps (the one definition)


def euler_zmyx_matrix(alpha, beta, gamma):
    """Orientation from Euler angles z -> (-y) -> x, eq. (10) (rad -> 3x3)."""
    ca, sa = jnp.cos(alpha), jnp.sin(alpha)
    cb, sb = jnp.cos(beta), jnp.sin(beta)
    cg, sg = jnp.cos(gamma), jnp.sin(gamma)
    # Row 2, column 2 reads c(beta)c(gamma) in the paper's print; the product Rz Ry(-b) Rx gives
    # c(alpha)c(gamma) - s(alpha)s(beta)s(gamma), used here (see docs/controller.md).
    return jnp.stack([
        jnp.stack([ca * cb, -ca * sb * sg - sa * cg, -ca * sb * cg + sa * sg], -1),
        jnp.stack([sa * cb, -sa * sb * sg + ca * cg, -sa * sb * cg - ca * sg], -1),
        jnp.stack([sb, cb * sg, cb * cg], -1),
    ], -2)


def orientation_error(r_actual, r_desired):
    """Error matrix, eq. (11): dR = R^T R_d (3x3)."""
    return jnp.swapaxes(r_actual, -1, -2) @ r_desired


def angle_axis_error(r_actual, r_desired):
    """Error vector eps = psi * a in the actual body frame, eq. (12) (safe at zero error)."""
    r = orientation_error(r_actual, r_desired)
    cos_psi = 0.5 * (r[..., 0, 0] + r[..., 1, 1] + r[..., 2, 2]) - 0.5
    v = jnp.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0],
                   r[..., 1, 0] - r[..., 0, 1]], -1)
    # psi = arccos(cos_psi) written as atan2(sin, cos) with sin = |v|/2, and psi/(2 sin psi) -> 1/2
    # as psi -> 0: both branches stay finite, so gradients exist at zero error too.
    s2 = 0.25 * jnp.sum(v * v, -1)
    small = s2 < 1e-12
    s = jnp.sqrt(jnp.where(small, 1.0, s2))
    psi = jnp.arctan2(s, cos_psi)
    scale = jnp.where(small, 0.5, psi / (2.0 * s))
    return v * scale[..., None]


def angle_axis_error_world(r_actual, r_desired):
    """The eq. (12) error vector expressed in PCS axes: R eps (rad)."""
    return (r_actual @ angle_axis_error(r_actual, r_desired)[..., None])[..., 0]


def euler_zmyx_angles(r):
    """Euler angles (alpha yaw about z, beta roll about -y, gamma pitch about x) of eq. (10)."""
    beta = jnp.arcsin(jnp.clip(r[..., 2, 0], -1.0, 1.0))
    alpha = jnp.arctan2(r[..., 1, 0], r[..., 0, 0])
    gamma = jnp.arctan2(r[..., 2, 1], r[..., 2, 2])
    return alpha, beta, gamma


def axes_inverse_map(axes, torque):
    """Joint torques tau from a PCS torque: solve [z1 z2 z3] tau = torque, eq. (17)/(22)."""
    m = jnp.swapaxes(axes, -1, -2)  # columns are the joint axes
    # Regularised solve: the axes of a 3-DoF joint are never exactly coplanar in range, but a
    # tiny Tikhonov term keeps the map finite at the edge.
    mtm = jnp.swapaxes(m, -1, -2) @ m + 1e-6 * jnp.eye(3)
    return jnp.linalg.solve(mtm, (jnp.swapaxes(m, -1, -2) @ torque[..., None]))[..., 0]
