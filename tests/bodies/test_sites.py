"""Site lattice: even spread, and geometry/gravity checked against independent constructions."""

import math

import numpy as np
import pytest

from tmgym.bodies import Ellipsoid
from tmgym.bodies.sites import SiteProperties, fibonacci_directions, fibonacci_sites, site_properties
from tmgym.constants import G


def test_directions_are_unit_and_equal_area():
    n = 2000
    d = fibonacci_directions(n)
    assert d.shape == (n, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-14)
    # An even lattice has its centroid at the origin and puts area-proportional counts in any cap.
    assert np.linalg.norm(d.mean(axis=0)) < 2e-3
    for axis in np.eye(3):
        for cos_cap in (0.9, 0.5, 0.0, -0.3):
            frac_expected = (1.0 - cos_cap) / 2.0  # cap area / sphere area
            frac = np.mean(d @ axis > cos_cap)
            assert abs(frac - frac_expected) < 3e-3  # golden-angle discrepancy is O(log n / n)


def test_nearest_neighbour_spacing_is_uniform():
    d = fibonacci_directions(500)
    cos = d @ d.T
    np.fill_diagonal(cos, -2.0)
    nn = np.arccos(np.clip(cos.max(axis=1), -1, 1))
    # Golden-angle lattices keep the nearest-neighbour distance within a narrow band.
    assert nn.min() / nn.max() > 0.6
    assert abs(np.median(nn) - math.sqrt(4 * math.pi / 500)) / math.sqrt(4 * math.pi / 500) < 0.15


@pytest.mark.parametrize("bad", [0, -3, 2.5, True, "10"])
def test_bad_n(bad):
    with pytest.raises(ValueError, match="n must be an integer"):
        fibonacci_directions(bad)


def test_sites_on_a_resting_sphere_are_flat_with_gm_over_r2():
    r = 265.0
    body = Ellipsoid.sphere(r, density=3000.0)
    lat, lon = fibonacci_sites(body, 64)
    sp = site_properties(body, lat, lon)
    assert isinstance(sp, SiteProperties) and len(sp) == 64
    g0 = G * 3000.0 * 4.0 / 3.0 * math.pi * r**3 / r**2
    np.testing.assert_allclose(np.linalg.norm(sp.point, axis=1), r, rtol=1e-12)
    np.testing.assert_allclose(sp.normal_gravity, g0, rtol=1e-10)
    np.testing.assert_allclose(sp.gravity_magnitude, g0, rtol=1e-10)
    assert np.all(sp.slope_deg < 1e-5)
    # The local frame is orthonormal and right-handed with up = normal.
    np.testing.assert_allclose(np.cross(sp.east, sp.north), sp.normal, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", sp.east, sp.normal), 0.0, atol=1e-12)


def test_sites_follow_their_directions():
    body = Ellipsoid.nominal()
    lat, lon = fibonacci_sites(body, 100)
    d = fibonacci_directions(100)
    sp = site_properties(body, lat, lon)
    unit = sp.point / np.linalg.norm(sp.point, axis=1, keepdims=True)
    np.testing.assert_allclose(unit, d, atol=1e-12)


def _fd_normal(body, lat, lon, h=1e-4):
    """Outward normal from the cross product of finite-difference tangents of surface_point (independent of the body's normal)."""
    p_lat = (body.surface_point(lat + h, lon)[0] - body.surface_point(lat - h, lon)[0]) / (2 * h)
    p_lon = (body.surface_point(lat, lon + h)[0] - body.surface_point(lat, lon - h)[0]) / (2 * h)
    n = np.cross(p_lon, p_lat)
    return n / np.linalg.norm(n)


def test_slope_on_the_nominal_ellipsoid_against_finite_difference_normal():
    body = Ellipsoid.nominal()
    lats = np.array([0.0, 0.0, 30.0, -45.0, 10.0])
    lons = np.array([0.0, 90.0, 20.0, 135.0, -60.0])
    sp = site_properties(body, lats, lons)
    for i in range(len(lats)):
        n = _fd_normal(body, lats[i], lons[i])
        g = body.acceleration(sp.point[i]) + body.omega**2 * np.array([sp.point[i][0], sp.point[i][1], 0.0])
        slope = math.degrees(math.acos(-n @ g / np.linalg.norm(g)))
        assert abs(sp.slope_deg[i] - slope) < 1e-5
        assert abs(sp.normal_gravity[i] - (-n @ g)) < 1e-9 * np.linalg.norm(g)
    # By symmetry the long-axis tip and the equatorial waist are level.
    assert sp.slope_deg[0] < 1e-6 and sp.slope_deg[1] < 1e-6
    assert sp.slope_deg[2] > 1.0


def test_scalar_in_length_one_out():
    sp = site_properties(Ellipsoid.nominal(), 10.0, 20.0)
    assert sp.point.shape == (1, 3) and sp.slope_deg.shape == (1,) and sp.east.shape == (1, 3)


def test_bad_latitude_and_shapes():
    body = Ellipsoid.nominal()
    with pytest.raises(ValueError, match="lat_deg"):
        site_properties(body, 95.0, 0.0)
    with pytest.raises(ValueError, match="same shape"):
        site_properties(body, [1.0, 2.0], [0.0])
    with pytest.raises(ValueError, match="Body"):
        site_properties("castalia", 0.0, 0.0)
