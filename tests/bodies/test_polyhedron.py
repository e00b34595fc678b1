"""Polyhedron gravity and geometry against independent references.

Oracles: the polyhedral-gravity package (Tsoulis' line-integral method, an independent code),
closed forms for the cube, numerical cubature for a tetrahedron, the exact ellipsoid field for
tessellated ellipsoids, the point-mass limit, and the solid-angle Laplacian.
"""

import math

import numpy as np
import pytest
import trimesh

from tmgym.bodies import Ellipsoid, Polyhedron, site_properties
from tmgym.constants import G
from body_helpers import oracle, shape




@pytest.fixture(scope="module")
def castalia():
    return Polyhedron.from_file(shape("castalia.obj"), unit="km", density=3000.0, rotation_period=19 * 3600.0,
                                mean_radius=265.0, principal_axes=True)


def _flight_points(body, n, rng):
    """Points from deep inside to far outside, many within metres of the surface."""
    lat = rng.uniform(-90, 90, n)
    lon = rng.uniform(-180, 180, n)
    pts, nrm = body.surface_point(lat, lon)
    h = np.concatenate([rng.uniform(-100, -0.01, n // 4), np.exp(rng.uniform(np.log(1e-3), np.log(2e3), n - n // 4))])
    return pts + nrm * rng.permutation(h)[:, None]


def test_castalia_matches_polyhedral_gravity_to_1e10(castalia):
    pg = oracle("polyhedral_gravity")
    rng = np.random.default_rng(7)
    pts = _flight_points(castalia, 600, rng)
    # The mesh was validated by trimesh (watertight, consistent, outward); polyhedral-gravity's own check
    # misjudges metre-scale meshes, so it is disabled (see shared/notes/astro-ecosystem.md 1.1).
    poly = pg.Polyhedron((castalia.vertices, castalia.faces), castalia.density,
                         integrity_check=pg.PolyhedronIntegrity.DISABLE)
    res = pg.GravityEvaluable(poly)(pts, parallel=True)
    u_ref = np.array([r[0] for r in res])
    g_ref = np.array([r[1] for r in res])
    u, g = castalia.direct_field(pts)
    assert np.max(np.abs(u / u_ref - 1.0)) < 1e-10
    assert np.max(np.linalg.norm(g - g_ref, axis=1) / np.linalg.norm(g_ref, axis=1)) < 1e-10
    # the Body interface gives the same numbers
    np.testing.assert_allclose(castalia.acceleration(pts), g, rtol=0, atol=1e-18)
    np.testing.assert_allclose(castalia.potential(pts), u, rtol=1e-15)


def _unit_cube(side=1.0, density=3000.0):
    box = trimesh.creation.box(extents=(side, side, side))
    return Polyhedron(box.vertices, box.faces, density=density, rotation_period=None, center=False,
                      principal_axes=False, unit="m", check_scale=False)


def test_cube_centre_and_corner_closed_forms():
    # U at the centre of a homogeneous cube of side a: G rho a^2 (3 ln(2 + sqrt 3) - pi/2); at a corner half
    # of that (eight cubes of side a make one of side 2a). The corner attraction per axis is
    # G rho a (2 ln((1 + sqrt 2) sqrt 2 / (1 + sqrt 3)) + pi/6).
    a = 10.0
    cube = _unit_cube(side=1.0)
    body = Polyhedron(cube.vertices * a, cube.faces, density=2000.0, rotation_period=None, center=False,
                      principal_axes=False, check_scale=False)
    k = G * 2000.0
    u0 = 3.0 * math.log(2.0 + math.sqrt(3.0)) - math.pi / 2.0
    u, g = body.direct_field(np.zeros(3))
    assert abs(u / (k * a * a) - u0) < 1e-13 * u0
    assert np.all(np.abs(g) < 1e-20)
    uc, gc = body.direct_field(np.array([a / 2, a / 2, a / 2]))
    assert abs(uc / (k * a * a) - u0 / 2.0) < 1e-13 * u0
    g_corner = 2.0 * math.log((1.0 + math.sqrt(2.0)) * math.sqrt(2.0) / (1.0 + math.sqrt(3.0))) + math.pi / 6.0
    np.testing.assert_allclose(gc / (k * a), -g_corner, rtol=1e-13)
    # an edge midpoint and a face centre give finite values between centre and corner
    ue, _ = body.direct_field(np.array([a / 2, a / 2, 0.0]))
    uf, _ = body.direct_field(np.array([a / 2, 0.0, 0.0]))
    assert uc < ue < uf < u


def test_cube_against_polyhedral_gravity_outside():
    pg = oracle("polyhedral_gravity")
    body = _unit_cube(side=1.0, density=3000.0)
    pts = np.array([[1.0, 2.0, 3.0], [0.6, 0.1, -0.2], [0.5000001, 0.2, 0.1], [-3.0, 0.0, 0.0]])
    res = pg.GravityEvaluable(pg.Polyhedron((body.vertices, body.faces), 3000.0))(pts)
    u, g = body.direct_field(pts)
    np.testing.assert_allclose(u, [r[0] for r in res], rtol=1e-12)
    np.testing.assert_allclose(g, [r[1] for r in res], rtol=1e-11, atol=1e-12 * np.abs(g).max())


def test_regular_tetrahedron_against_cubature():
    v = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) * 5.0
    f = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    body = Polyhedron(v, f, density=1000.0, rotation_period=None, center=False, principal_axes=False,
                      check_scale=False)
    assert abs(body.volume - 8.0 / 3.0 * 125.0) < 1e-9
    x = np.array([7.0, -2.0, 3.0])
    # U/G rho = integral of 1/|r - x| over the tetrahedron: Gauss-Legendre on the cube mapped onto it
    # (Duffy collapse s = u, t = (1-u) v, w = (1-u)(1-v) q), smooth since x is outside.
    nodes, weights = np.polynomial.legendre.leggauss(40)
    q = 0.5 * (nodes + 1.0)
    wq = 0.5 * weights
    u, vv, qq = np.meshgrid(q, q, q, indexing="ij")
    wt = (wq[:, None, None] * wq[None, :, None] * wq[None, None, :]) * (1 - u) ** 2 * (1 - vv)
    s_, t_, w_ = u, (1 - u) * vv, (1 - u) * (1 - vv) * qq
    e = v[1:] - v[0]
    r = v[0] + s_[..., None] * e[0] + t_[..., None] * e[1] + w_[..., None] * e[2] - x
    d = np.linalg.norm(r, axis=-1)
    jac = abs(np.linalg.det(e))
    u_ref = jac * np.sum(wt / d)
    g_ref = jac * np.einsum("ijk,ijkl->l", wt / d**3, r)
    u_val, g_val = body.direct_field(x)
    assert abs(u_val / (G * 1000.0) - u_ref) < 1e-12 * u_ref
    np.testing.assert_allclose(g_val / (G * 1000.0), g_ref, rtol=1e-11)


def test_laplacian_is_minus_4_pi_g_rho_inside_and_zero_outside(castalia):
    rng = np.random.default_rng(3)
    pts = rng.uniform(-1, 1, size=(1200, 3)) * np.abs(castalia.vertices).max(axis=0)
    inside_ref = castalia.to_trimesh().contains(pts)  # trimesh ray test: an independent classification
    lap = castalia.laplacian(pts)
    k = 4.0 * math.pi * G * castalia.density
    assert inside_ref.sum() > 150 and (~inside_ref).sum() > 150
    np.testing.assert_allclose(lap[inside_ref], -k, rtol=1e-12)
    assert np.max(np.abs(lap[~inside_ref])) < 1e-12 * k
    np.testing.assert_array_equal(castalia.is_inside(pts), inside_ref)


def test_gradient_of_the_potential_is_the_acceleration(castalia):
    rng = np.random.default_rng(11)
    pts = _flight_points(castalia, 40, rng)
    h = 1e-3
    u, g = castalia.direct_field(pts)
    fd = np.stack([(castalia.direct_field(pts + h * e)[0] - castalia.direct_field(pts - h * e)[0]) / (2 * h)
                   for e in np.eye(3)], axis=1)
    assert np.max(np.linalg.norm(fd - g, axis=1) / np.linalg.norm(g, axis=1)) < 1e-6


def test_far_field_tends_to_point_mass(castalia):
    d = np.array([[1.0, 2.0, -0.5], [0.0, 0.0, 1.0], [-3.0, 1.0, 0.2]])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    for r in (1e4, 1e5):
        u, g = castalia.direct_field(d * r)
        gm = castalia.gm
        quad = (castalia.bounding_radius / r) ** 2  # relative size of the quadrupole term
        assert np.max(np.abs(u * r / gm - 1.0)) < quad
        np.testing.assert_allclose(g * r**2 / gm, -d, atol=3 * quad)


@pytest.mark.parametrize("subdivisions", [(2, 3, 4)])
def test_tessellated_ellipsoid_converges_to_the_exact_field(subdivisions):
    axes = np.array(Ellipsoid.nominal().semi_axes)
    exact = Ellipsoid(tuple(axes), density=3000.0, rotation_period=None)
    rng = np.random.default_rng(5)
    d = rng.normal(size=(200, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pts = d * axes * rng.uniform(1.05, 3.0, size=(200, 1))
    errs = []
    for s in subdivisions:
        ico = trimesh.creation.icosphere(subdivisions=s)
        v = np.asarray(ico.vertices) * axes  # vertices on the ellipsoid
        body = Polyhedron(v, ico.faces, density=3000.0, rotation_period=None, center=False, principal_axes=False)
        # match the mass, so what remains is the shape error of the tessellation
        body = Polyhedron(v, ico.faces, density=3000.0 * exact.volume / body.volume, rotation_period=None,
                          center=False, principal_axes=False)
        _, g = body.direct_field(pts)
        g_ref = exact.acceleration(pts)
        errs.append(np.max(np.linalg.norm(g - g_ref, axis=1) / np.linalg.norm(g_ref, axis=1)))
    # the error falls ~4x per subdivision (faces x4, chord error / 4)
    assert errs[0] > errs[1] > errs[2]
    assert errs[1] < errs[0] / 3.0 and errs[2] < errs[1] / 3.0
    assert errs[2] < 1e-3


def test_scaled_castalia_radius_and_principal_axes(castalia):
    assert abs(castalia.mean_radius - 265.0) < 1e-9
    assert abs(castalia.volume - 4.0 / 3.0 * math.pi * 265.0**3) < 1e-6 * castalia.volume
    inertia = castalia.inertia_tensor
    off = inertia - np.diag(np.diag(inertia))
    assert np.max(np.abs(off)) < 1e-10 * np.max(np.abs(inertia))
    assert inertia[0, 0] < inertia[1, 1] < inertia[2, 2]  # x minimum, z maximum moment (the paper's frame)
    np.testing.assert_allclose(castalia.center_of_mass, 0.0, atol=1e-9)
    assert castalia.mass == pytest.approx(3000.0 * castalia.volume)
    # the long axis is x: the extent along x is the largest
    ext = np.ptp(castalia.vertices, axis=0)
    assert ext[0] > ext[1] > ext[2]


def test_surface_point_is_the_outermost_crossing(castalia):
    rng = np.random.default_rng(2)
    lat = rng.uniform(-89, 89, 400)
    lon = rng.uniform(-180, 180, 400)
    pts, nrm = castalia.surface_point(lat, lon)
    assert np.max(np.abs(castalia.surface_function(pts))) < 1e-9
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-12)
    lat2, lon2 = castalia.lat_lon(pts)
    np.testing.assert_allclose(lat2, lat, atol=1e-9)
    # beyond the point the ray never re-enters: winding number 0 at points further out
    d = pts / np.linalg.norm(pts, axis=1, keepdims=True)
    for s in (0.01, 1.0, 30.0, 200.0):
        assert np.all(castalia.winding_number(pts + s * d) < 1e-9)
    # and the facet normal faces outwards along the ray
    assert np.all(np.einsum("ij,ij->i", nrm, d) > 0.0)
    p1, n1 = castalia.surface_point(10.0, 20.0)
    assert p1.shape == (3,) and n1.shape == (3,)


def test_surface_point_takes_the_outer_crossing_on_a_concave_body():
    # a thick ring around the origin: every ray from the centre crosses the inner wall, then the outer one
    ring = trimesh.creation.annulus(r_min=100.0, r_max=200.0, height=50.0, sections=64)
    body = Polyhedron(ring.vertices, ring.faces, density=2000.0, rotation_period=None, center=False,
                      principal_axes=False)
    p, n = body.surface_point(np.zeros(5), np.linspace(0.0, 300.0, 5))
    r = np.linalg.norm(p, axis=1)
    assert np.all(r > 199.0) and np.all(r <= 200.0 + 1e-9)  # the outer wall, not the inner one at ~100 m
    assert np.all(np.einsum("ij,ij->i", n, p / r[:, None]) > 0.99)


def test_surface_function_sign_and_zero_on_facets(castalia):
    rng = np.random.default_rng(4)
    f = rng.integers(0, len(castalia.faces), 500)
    w = rng.dirichlet([1.0, 1.0, 1.0], size=500)
    on = np.einsum("ij,ijk->ik", w, castalia.vertices[castalia.faces[f]])
    assert np.max(np.abs(castalia.surface_function(on))) < 1e-9
    n = castalia.normal(on + 1e-4 * castalia.arrays.face_normals[f])
    assert np.mean(np.einsum("ij,ij->i", n, castalia.arrays.face_normals[f]) > 0.999) > 0.99
    pts = rng.uniform(-500, 500, size=(2000, 3))
    sf = castalia.surface_function(pts)
    wn = castalia.winding_number(pts)
    np.testing.assert_array_equal(sf < 0, wn > 0.5)
    # |f| is the distance to the mesh: compare with trimesh's closest-point query
    _, dist, _ = trimesh.proximity.closest_point(castalia.to_trimesh(), pts[:300])
    np.testing.assert_allclose(np.abs(sf[:300]), dist, rtol=1e-9, atol=1e-9)


def test_sites_on_castalia(castalia):
    lat = np.array([0.0, 30.0, -45.0])
    lon = np.array([90.0, -10.0, 170.0])
    sp = site_properties(castalia, lat, lon)
    for i in range(3):
        g = castalia.acceleration(sp.point[i]) + castalia.omega**2 * np.array([*sp.point[i][:2], 0.0])
        slope = math.degrees(math.acos(-sp.normal[i] @ g / np.linalg.norm(g)))
        assert abs(slope - sp.slope_deg[i]) < 1e-9
    assert np.all(sp.normal_gravity > 0.0)


def test_bad_arguments():
    cube = _unit_cube()
    with pytest.raises(ValueError, match="density"):
        Polyhedron(cube.vertices * 100, cube.faces, density=-1.0)
    with pytest.raises(ValueError, match="unit"):
        Polyhedron(cube.vertices * 100, cube.faces, unit="ft")
    with pytest.raises(ValueError, match="field"):
        Polyhedron(cube.vertices * 100, cube.faces, field="fast")
    with pytest.raises(ValueError, match="mean_radius"):
        Polyhedron(cube.vertices * 100, cube.faces, mean_radius=0.0)
    with pytest.raises(ValueError, match="points"):
        cube.acceleration(np.array([np.nan, 0.0, 0.0]))


def test_fast_atan2_matches_libm_to_two_ulp_in_every_quadrant():
    """The solid angle's inlined atan2 against numpy's (libm), over magnitudes 1e-8..1e8, the axes, the diagonals
    and signed zeros; all four quadrants and both branches of its range reduction."""
    from numba import njit

    from tmgym.bodies._polyhedron_direct import fast_atan2

    @njit
    def many(y, x, out):
        for i in range(y.shape[0]):
            out[i] = fast_atan2(y[i], x[i])

    rng = np.random.default_rng(8)
    n = 200_000
    y = rng.standard_normal(n) * 10.0 ** rng.uniform(-8, 8, n)
    x = rng.standard_normal(n) * 10.0 ** rng.uniform(-8, 8, n)
    y[:100] = 0.0
    x[100:200] = 0.0
    y[200:300] = x[200:300]
    y[300:400] = -x[300:400]
    y[400:410] = -0.0
    x[410:420] = -0.0
    out = np.empty(n)
    many(y, x, out)
    ref = np.arctan2(y, x)
    ulps = np.abs(out - ref) / np.spacing(np.abs(ref) + 1e-300)
    assert ulps.max() <= 2.0
    assert np.array_equal(np.signbit(out[:420]), np.signbit(ref[:420]))  # signed zeros and the branch cut
