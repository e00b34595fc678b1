"""Exact ellipsoid gravity against independent references."""

import math

import numpy as np
import pytest
from scipy import integrate, optimize
from scipy.special import elliprd, elliprf

from tmgym.bodies import Ellipsoid
from tmgym.bodies.carlson import carlson_rd, carlson_rd_cyclic, carlson_rf
from tmgym.constants import G


def _macmillan(body: Ellipsoid, p: np.ndarray):
    """Potential and acceleration by direct quadrature of MacMillan's defining integrals.

    U = 3/4 GM int_lam^inf (1 - sum x_i^2/(a_i^2+u)) du / Delta(u),
    g_i = -3/2 GM x_i int_lam^inf du / ((a_i^2+u) Delta(u)), Delta = sqrt(prod (a_i^2+u)),
    integrated in t = (a^2+u)^(-1/2) over a finite interval, with lam found by brentq.
    """
    a2, b2, c2 = (s * s for s in body.semi_axes)
    x2 = p * p
    f = lambda u: x2[0] / (a2 + u) + x2[1] / (b2 + u) + x2[2] / (c2 + u) - 1.0  # noqa: E731
    lam = 0.0 if f(0.0) <= 0 else optimize.brentq(f, 0.0, 1e3 * (a2 + p @ p), xtol=1e-14, rtol=1e-15)
    delta = lambda u: math.sqrt((a2 + u) * (b2 + u) * (c2 + u))  # noqa: E731
    u_of = lambda t: 1.0 / (t * t) - a2  # noqa: E731
    t0 = 1.0 / math.sqrt(a2 + lam)
    kw = dict(epsabs=0.0, epsrel=1e-13, limit=200)

    def quad_u(func):  # int_lam^inf func(u) du
        return integrate.quad(lambda t: func(u_of(t)) * 2.0 / t**3 if t > 0 else 0.0, 0.0, t0, **kw)[0]

    gm = body.gm
    u_val = 0.75 * gm * quad_u(lambda u: -f(u) / delta(u))
    acc = [-1.5 * gm * p[i] * quad_u(lambda u, s=s: 1.0 / ((s + u) * delta(u))) for i, s in enumerate((a2, b2, c2))]
    return u_val, np.array(acc)


def test_carlson_matches_scipy():
    rng = np.random.default_rng(0)
    args = 10.0 ** rng.uniform(-3, 4, size=(500, 3))
    for x, y, z in args:
        assert carlson_rf(x, y, z) == pytest.approx(elliprf(x, y, z), rel=2e-15)
        assert carlson_rd(x, y, z) == pytest.approx(elliprd(x, y, z), rel=2e-15)
        rdx, rdy, rdz = carlson_rd_cyclic(x, y, z)
        assert rdx == pytest.approx(elliprd(y, z, x), rel=2e-15)
        assert rdy == pytest.approx(elliprd(x, z, y), rel=2e-15)
        assert rdz == pytest.approx(elliprd(x, y, z), rel=2e-15)


@pytest.mark.parametrize("axes", [(420.66, 210.33, 210.33), (500.0, 300.0, 200.0)])
def test_gravity_matches_direct_quadrature(axes):
    body = Ellipsoid(axes, density=3000.0)
    rng = np.random.default_rng(1)
    dirs = rng.normal(size=(12, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    surface, _ = body.surface_point(np.degrees(np.arcsin(dirs[:, 2])), np.degrees(np.arctan2(dirs[:, 1], dirs[:, 0])))
    points = surface * rng.uniform(1.0 + 1e-9, 4.0, size=(12, 1))
    for p in points:
        u_ref, g_ref = _macmillan(body, p)
        assert body.potential(p) == pytest.approx(u_ref, rel=1e-10)
        np.testing.assert_allclose(body.acceleration(p), g_ref, rtol=1e-10, atol=1e-10 * np.linalg.norm(g_ref))


def test_sphere_is_a_point_mass_outside():
    sphere = Ellipsoid.sphere(265.0, density=3000.0)
    rng = np.random.default_rng(2)
    pts = rng.normal(size=(200, 3))
    pts *= rng.uniform(265.0, 5000.0, size=(200, 1)) / np.linalg.norm(pts, axis=1, keepdims=True)
    r = np.linalg.norm(pts, axis=1)
    np.testing.assert_allclose(sphere.potential(pts), sphere.gm / r, rtol=1e-13)
    np.testing.assert_allclose(sphere.acceleration(pts), -sphere.gm * pts / r[:, None] ** 3, rtol=1e-12, atol=0)


def test_surface_gravity_of_paper_sphere():
    sphere = Ellipsoid.sphere(265.0, density=3000.0)
    g = np.linalg.norm(sphere.acceleration([265.0, 0.0, 0.0]))
    assert g == pytest.approx(4.0 / 3.0 * math.pi * G * 3000.0 * 265.0, rel=1e-13)
    assert round(g * 1e3, 3) == 0.222  # mm/s^2, the paper's value


def test_far_field_tends_to_point_mass():
    body = Ellipsoid.nominal()
    for r in (1e4, 1e5, 1e6):
        p = np.array([r, 0.3 * r, -0.2 * r]) / 1.06
        rr = np.linalg.norm(p)
        g = np.linalg.norm(body.acceleration(p))
        # the quadrupole correction is of order (a / r)^2
        assert abs(g / (body.gm / rr**2) - 1.0) < 2.0 * (body.semi_axes[0] / rr) ** 2


def test_field_is_smooth_across_the_surface():
    """Just below the surface the engine sees the analytic continuation of the exterior field."""
    body = Ellipsoid.nominal()
    p, n = body.surface_point(np.array([10.0, 60.0, -40.0]), np.array([30.0, -120.0, 80.0]))
    for eps in (1e-3, 1e-2):
        out = body.acceleration(p + eps * n)
        inside = body.acceleration(p - eps * n)
        on = body.acceleration(p)
        # central difference: symmetric to second order, no kink
        np.testing.assert_allclose(0.5 * (out + inside), on, rtol=0, atol=1e-8 * np.linalg.norm(on))
        assert np.all(body.surface_function(p - eps * n) < 0)


def test_nominal_body_matches_the_paper():
    body = Ellipsoid.nominal()
    a, b, c = body.semi_axes
    assert (a * b * c) ** (1 / 3) == pytest.approx(265.0, rel=1e-12)
    assert a / c == pytest.approx(2.0) and b == pytest.approx(c)
    assert body.rotation_period == pytest.approx(19 * 3600.0)
    assert body.density == 3000.0
    assert body.mean_radius == pytest.approx(265.0, rel=1e-12)


def test_surface_point_roundtrip():
    body = Ellipsoid((500.0, 300.0, 200.0))
    lat = np.array([0.0, 45.0, -30.0, 89.0, -89.0])
    lon = np.array([0.0, 45.0, 170.0, -100.0, 10.0])
    p, n = body.surface_point(lat, lon)
    np.testing.assert_allclose(body.surface_function(p), 0.0, atol=1e-10)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    np.testing.assert_allclose(n, body.normal(p), atol=1e-14)
    la, lo = body.lat_lon(p)
    np.testing.assert_allclose(la, lat, atol=1e-10)
    np.testing.assert_allclose(lo, lon, atol=1e-10)


def test_effective_gravity_adds_centrifugal():
    body = Ellipsoid.nominal()
    p = np.array([300.0, 200.0, 100.0])
    w = 2 * math.pi / (19 * 3600.0)
    np.testing.assert_allclose(body.effective_gravity(p) - body.acceleration(p), [w * w * 300.0, w * w * 200.0, 0.0],
                               rtol=1e-14)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(semi_axes=(-1.0, 1.0, 1.0)), "semi_axes"),
        (dict(semi_axes=(0.0, 0.0, 0.0)), "semi_axes"),
        (dict(semi_axes=(100.0, 200.0, 50.0)), "semi_axes"),
        (dict(semi_axes=(100.0, 50.0, float("nan"))), "semi_axes"),
        (dict(density=0.0), "density"),
        (dict(density=-3.0), "density"),
        (dict(rotation_period=-5.0), "rotation_period"),
    ],
)
def test_bad_body_parameters_are_refused(kwargs, name):
    with pytest.raises(ValueError, match=name):
        Ellipsoid(**kwargs)


def test_bad_points_are_refused():
    body = Ellipsoid.nominal()
    with pytest.raises(ValueError, match="points"):
        body.acceleration([np.nan, 0.0, 300.0])
    with pytest.raises(ValueError, match="points"):
        body.potential(np.zeros((3, 2)))
