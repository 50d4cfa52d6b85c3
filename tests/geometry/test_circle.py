"""Circle fits against known circles and an independent least-squares solution."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import least_squares

from pincal.geometry.circle import fit_circle, fit_plane, fit_sweep, joint_scale


def _circle(rng, n=36, arc=2 * np.pi, noise=0.0, scale=1.0):
    center = rng.uniform(-1, 1, 3)
    rot = pin.exp3(rng.normal(size=3))
    normal, u = rot[:, 2], rot[:, 0]
    v = np.cross(normal, u)
    radius = rng.uniform(0.05, 0.8)
    q = np.linspace(-arc / 2, arc / 2, n) + rng.uniform(-1, 1)
    ang = scale * q[:, None]
    points = center + radius * (np.cos(ang) * u + np.sin(ang) * v)
    return points + rng.uniform(-noise, noise, points.shape), q, center, normal, radius, u


@pytest.mark.parametrize("method", ["algebraic", "geometric", "sweep"])
@pytest.mark.parametrize("arc_deg", [360, 90, 20])
def test_noise_free_circles_exact(method, arc_deg):
    rng = np.random.default_rng(arc_deg)
    points, q, center, normal, radius, u = _circle(rng, arc=np.deg2rad(arc_deg) * 35 / 36)
    fit = fit_circle(points, q, method)
    np.testing.assert_allclose(fit.center, center, atol=1e-9)
    np.testing.assert_allclose(fit.normal, normal, atol=1e-9)  # oriented by the sweep direction
    assert abs(fit.radius - radius) < 1e-9
    np.testing.assert_allclose(fit.zero_direction, u, atol=1e-9)
    assert fit.max_residual < 1e-9
    np.testing.assert_allclose(fit.point_at(q), points, atol=1e-9)


def test_reversed_sweep_flips_normal():
    rng = np.random.default_rng(1)
    points, q, center, normal, radius, u = _circle(rng)
    for method in ("algebraic", "geometric", "sweep"):
        fit = fit_circle(points, -q, method)
        np.testing.assert_allclose(fit.normal, -normal, atol=1e-9)


def test_sweep_fit_equals_full_least_squares():
    """The moments shortcut gives the constrained least-squares optimum on the raw points."""
    rng = np.random.default_rng(2)
    points, q, *_ = _circle(rng, n=50, arc=np.deg2rad(120), noise=1e-4)
    fit = fit_sweep(points, q)

    def residuals(x):
        rot = pin.exp3(x[3:6])
        u, v = rot[:, 0], rot[:, 1]
        return (x[:3] + x[6] * (np.cos(q)[:, None] * u + np.sin(q)[:, None] * v) - points).ravel()

    n0 = fit.normal
    frame = np.column_stack([fit.zero_direction, np.cross(n0, fit.zero_direction), n0])
    start = np.r_[fit.center + 1e-3, pin.log3(frame) + 1e-3, fit.radius * 1.01]
    sol = least_squares(residuals, start, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    rot = pin.exp3(sol.x[3:6])
    np.testing.assert_allclose(fit.center, sol.x[:3], atol=1e-10)
    np.testing.assert_allclose(fit.normal, rot[:, 2], atol=1e-9)
    assert abs(fit.radius - sol.x[6]) < 1e-10


def test_joint_scale_detects_encoder_scale_error():
    rng = np.random.default_rng(3)
    noise = 1e-5
    points, q, *_ = _circle(rng, n=72, noise=noise, scale=1.002)
    fit = fit_sweep(points, q)
    s, std = joint_scale(points, q, fit)
    assert abs(s - 1.002) < 5 * std and std < 1e-4
    points, q, *_ = _circle(rng, n=72, noise=noise, scale=1.0)
    s, std = joint_scale(points, q, fit_sweep(points, q))
    assert abs(s - 1.0) < 5 * std
    assert fit_sweep(points, q, fit_scale=True).scale == pytest.approx(s, abs=5 * std)


def test_plane_fit():
    rng = np.random.default_rng(4)
    normal = pin.exp3(rng.normal(size=3))[:, 2]
    basis = np.linalg.svd(normal[None])[2][1:]
    points = rng.uniform(-1, 1, (20, 2)) @ basis + 0.3 * normal
    plane, res = fit_plane(points)
    assert abs(abs(plane.normal @ normal) - 1) < 1e-12
    assert np.abs(res).max() < 1e-12
    assert abs(abs(plane.offset) - 0.3) < 1e-12
