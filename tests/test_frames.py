"""Euler angles (eq. 10) and the angle-axis error (eq. 11-13) against numpy references."""

import jax
import numpy as np
import pytest

jax.config.update("jax_enable_x64", False)

from mjx_walk.control import frames  # noqa: E402

rng = np.random.default_rng(0)


def rot(axis, a):
    c, s = np.cos(a), np.sin(a)
    x, y, z = axis
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + s * k + (1 - c) * k @ k


def test_eq10_is_z_then_minus_y_then_x():
    for _ in range(20):
        a, b, g = rng.uniform(-1.2, 1.2, 3)
        ref = rot((0, 0, 1), a) @ rot((0, -1, 0), b) @ rot((1, 0, 0), g)
        got = np.asarray(frames.euler_zmyx_matrix(a, b, g))
        np.testing.assert_allclose(got, ref, atol=1e-5)
        # Every printed entry of eq. (10) except the (2,2) typo.
        ca, sa, cb, sb, cg, sg = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(g), np.sin(g)
        printed = np.array([[ca * cb, -ca * sb * sg - sa * cg, -ca * sb * cg + sa * sg],
                            [sa * cb, np.nan, -sa * sb * cg - ca * sg],
                            [sb, cb * sg, cb * cg]])
        mask = ~np.isnan(printed)
        np.testing.assert_allclose(got[mask], printed[mask], atol=1e-5)


def test_euler_angles_roundtrip():
    for _ in range(20):
        a, b, g = rng.uniform(-1.2, 1.2, 3)
        r = frames.euler_zmyx_matrix(a, b, g)
        np.testing.assert_allclose(np.array(frames.euler_zmyx_angles(r)), [a, b, g], atol=1e-4)


def angle_axis_ref(ra, rd):
    r = ra.T @ rd
    psi = np.arccos(np.clip(0.5 * np.trace(r) - 0.5, -1, 1))
    if psi < 1e-9:
        return np.zeros(3)
    a = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / (2 * np.sin(psi))
    return psi * a


def test_eq11_12_angle_axis_against_numpy():
    for _ in range(30):
        ra = rot(rng.normal(size=3) / np.linalg.norm(rng.normal(size=3)) if False else
                 (lambda v: v / np.linalg.norm(v))(rng.normal(size=3)), rng.uniform(-2, 2))
        rd = rot((lambda v: v / np.linalg.norm(v))(rng.normal(size=3)), rng.uniform(-2, 2))
        got = np.asarray(frames.angle_axis_error(ra.astype(np.float32), rd.astype(np.float32)))
        ref = angle_axis_ref(ra, rd)
        if np.linalg.norm(ref) > 3.0:  # near pi the axis sign is ill-conditioned
            continue
        np.testing.assert_allclose(got, ref, atol=2e-3)


def test_error_is_rotation_taking_actual_to_desired():
    ra = rot((1, 0, 0), 0.3)
    rd = np.eye(3)
    eps = np.asarray(frames.angle_axis_error_world(ra, rd))
    np.testing.assert_allclose(eps, [-0.3, 0, 0], atol=1e-5)


def test_zero_error_is_safe_and_differentiable():
    r = np.eye(3, dtype=np.float32)
    np.testing.assert_allclose(np.asarray(frames.angle_axis_error(r, r)), 0.0, atol=1e-7)
    g = jax.grad(lambda x: frames.angle_axis_error(frames.euler_zmyx_matrix(0.0, 0.0, x), r)[0])(0.0)
    assert np.isfinite(g) and g == pytest.approx(-1.0, abs=1e-3)


def test_axes_inverse_map():
    for _ in range(10):
        axes = np.stack([(lambda v: v / np.linalg.norm(v))(rng.normal(size=3)) for _ in range(3)])
        tau = rng.normal(size=3)
        ref = np.linalg.solve(axes.T, tau)
        got = np.asarray(frames.axes_inverse_map(axes.astype(np.float32), tau.astype(np.float32)))
        if np.linalg.cond(axes) < 20:
            np.testing.assert_allclose(got, ref, rtol=1e-3, atol=1e-3)
