"""Surface distance: against exact arcs on a sphere and arc lengths integrated with scipy on ellipsoids."""

import numpy as np
import pytest
from scipy.integrate import quad

from tmgym.bodies import Ellipsoid
from tmgym.bodies.geodesy import surface_distance


def _section_arc_length(axes, u, w, theta):
    """Length of the plane section r(phi) (d(phi) = cos phi u + sin phi w) of an ellipsoid, by quadrature."""
    axes = np.asarray(axes, float)

    def speed(phi):
        d = np.cos(phi) * u + np.sin(phi) * w
        dd = -np.sin(phi) * u + np.cos(phi) * w
        q = np.sum((d / axes) ** 2)
        r = q ** -0.5
        dr = -0.5 * q ** -1.5 * 2.0 * np.sum(d * dd / axes**2)
        return np.hypot(r, dr)

    return quad(speed, 0.0, theta, epsabs=0.0, epsrel=1e-13, limit=200)[0]


def test_sphere_matches_great_circle_arcs():
    sphere = Ellipsoid.sphere(265.0)
    rng = np.random.default_rng(1)
    a, _ = sphere.surface_point(rng.uniform(-80, 80, 50), rng.uniform(-180, 180, 50))
    b, _ = sphere.surface_point(rng.uniform(-80, 80, 50), rng.uniform(-180, 180, 50))
    exact = 265.0 * np.arccos(np.clip(np.sum(a * b, axis=1) / 265.0**2, -1, 1))
    got = surface_distance(sphere, a, b)
    # chord-vs-arc bound (delta^2 / 24) with delta <= 0.01 rad
    np.testing.assert_allclose(got, exact, rtol=0.01**2 / 24 * 1.01, atol=1e-9)
    assert np.all(got <= exact + 1e-9)  # an inscribed polyline is never longer


def test_coincident_and_antipodal_points():
    body = Ellipsoid.nominal()
    p, _ = body.surface_point(0.0, 0.0)
    assert surface_distance(body, p, p) == 0.0
    a, b, c = body.semi_axes
    # antipodal: the x-z section, half the ellipse's circumference, 2 a E(1 - c^2/a^2)
    from scipy.special import ellipe
    half = 2.0 * a * ellipe(1.0 - c**2 / a**2)
    assert surface_distance(body, p, -p) == pytest.approx(half, rel=1e-4)


def test_triaxial_section_against_quadrature_and_second_order_convergence():
    body = Ellipsoid(semi_axes=(500.0, 300.0, 200.0), rotation_period=None)
    rng = np.random.default_rng(7)
    lat = rng.uniform(-60, 60, (2, 6))
    lon = rng.uniform(-180, 180, (2, 6))
    pa, _ = body.surface_point(lat[0], lon[0])
    pb, _ = body.surface_point(lat[1], lon[1])
    exact = []
    for x, y in zip(pa, pb):
        u = x / np.linalg.norm(x)
        v = y / np.linalg.norm(y)
        w = v - u.dot(v) * u
        theta = np.arctan2(np.linalg.norm(w), u.dot(v))
        exact.append(_section_arc_length(body.semi_axes, u, w / np.linalg.norm(w), theta))
    exact = np.array(exact)
    errors = []
    for step in (0.04, 0.02, 0.01):
        got = surface_distance(body, pa, pb, max_segment_angle=step)
        errors.append(np.max(np.abs(got - exact) / exact))
    assert errors[-1] < 1e-4
    # second order: halving the segment angle cuts the error about four-fold
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 3.0) & (ratios < 5.0)), (errors, ratios)


def test_bad_input_is_refused_with_names():
    body = Ellipsoid.nominal()
    p, _ = body.surface_point(0.0, 0.0)
    with pytest.raises(ValueError, match="max_segment_angle"):
        surface_distance(body, p, p, max_segment_angle=0.0)
    with pytest.raises(ValueError, match="points_b"):
        surface_distance(body, p, [np.nan, 0, 0])
    with pytest.raises(ValueError, match="same shape"):
        surface_distance(body, p, np.stack([p, p]))
    with pytest.raises(ValueError, match="max_segments"):
        surface_distance(body, p, p, max_segments=0)


def test_generic_body_path_agrees_with_the_ellipsoid_shortcut():
    """Bodies other than Ellipsoid go through surface_point(lat, lon); on an ellipsoid both routes agree."""

    class ViaLatLon(Ellipsoid):  # not an Ellipsoid by type, so the generic projection is used
        pass

    fast = Ellipsoid.nominal()
    generic = ViaLatLon(semi_axes=fast.semi_axes)
    rng = np.random.default_rng(3)
    a, _ = fast.surface_point(rng.uniform(-70, 70, 20), rng.uniform(-180, 180, 20))
    b, _ = fast.surface_point(rng.uniform(-70, 70, 20), rng.uniform(-180, 180, 20))
    np.testing.assert_allclose(surface_distance(generic, a, b), surface_distance(fast, a, b), rtol=1e-12)


def test_a_batch_never_changes_a_distance():
    body = Ellipsoid.nominal()
    rng = np.random.default_rng(4)
    a, _ = body.surface_point(rng.uniform(-70, 70, 30), rng.uniform(-180, 180, 30))
    b, _ = body.surface_point(rng.uniform(-70, 70, 30), rng.uniform(-180, 180, 30))
    batch = surface_distance(body, a, b)
    one_by_one = np.array([surface_distance(body, x, y) for x, y in zip(a, b)])
    np.testing.assert_array_equal(batch, one_by_one)
