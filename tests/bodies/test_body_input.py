"""Bad body parameters and bad points: a ValueError naming the parameter and its range, before compiled code runs.

The reproducers of issue #17 (a period of 1e-300 s, ``body.normal([0, 0, 0])``, points 1e154 m away) and the
probes of its "accepted or unclear" list that concern bodies. Each compiled entry point is replaced by a trap
while the bad call runs, so a check that happened only inside compiled code would fail the test.
"""

import math

import numpy as np
import pytest
import trimesh

from tmgym.bodies import Ellipsoid, Polyhedron, embedded_irregular, load_body, local_frame, site_properties
from tmgym.bodies import base as body_base
from tmgym.bodies import kernel as body_kernel
from tmgym.bodies import polyhedron as poly_module
from tmgym.bodies.base import (DENSITY_RANGE_KG_M3, MAX_POINT_DISTANCE_M, MIN_ROTATION_PERIOD_S, SIZE_RANGE_M,
                               lat_lon_of)
from tmgym.bodies.geodesy import surface_distance
from tmgym.bodies.sites import MAX_SITES, fibonacci_directions


@pytest.fixture
def no_compiled_code(monkeypatch):
    """Replace every compiled entry point a body method calls by a trap that fails the test if reached."""

    def trap(*_args, **_kwargs):
        raise AssertionError("compiled code was reached before the bad input was refused")

    for name in ("gravity_many", "potential_many", "surface_function_many", "surface_normal_many"):
        monkeypatch.setattr(body_kernel, name, trap)
    monkeypatch.setattr(body_base._k, "gravity_many", trap)
    monkeypatch.setattr(poly_module, "run_chunked", trap)
    monkeypatch.setattr(poly_module, "build_arrays", trap)


@pytest.fixture(scope="module")
def cube_mesh():
    box = trimesh.creation.box(extents=(300.0, 300.0, 300.0))
    return np.asarray(box.vertices), np.asarray(box.faces)


@pytest.fixture(scope="module")
def small_irregular():
    return embedded_irregular(subdivisions=1)


# --- body parameters ------------------------------------------------------------------------------------------

BAD_ELLIPSOID = [
    (dict(rotation_period=1e-300), "rotation_period"),  # issue #17: burnt the step budget, timeout at t = 0
    (dict(rotation_period=0.5), r"rotation_period must be a duration in \[1 s, inf\]"),
    (dict(rotation_period=-3600.0), "retrograde=True"),
    (dict(rotation_period=-math.inf), "rotation_period"),
    (dict(rotation_period=math.nan), "rotation_period"),
    (dict(rotation_period="3600"), "rotation_period must be a real number"),
    (dict(rotation_period=True), "rotation_period must be a real number"),
    (dict(rotation_period=3600 + 0j), "rotation_period must be a real number"),
    (dict(retrograde=1), "retrograde must be True or False"),
    (dict(retrograde="yes"), "retrograde must be True or False"),
    (dict(density=None), "density must be a real number"),
    (dict(density="3000"), "density must be a real number"),
    (dict(density=1e-300), r"density must lie in \[100, 25000\] kg/m\^3"),
    (dict(density=3.0), "density"),  # g/cm^3 given for kg/m^3
    (dict(density=3e6), "density"),
    (dict(density=math.inf), "density"),
    (dict(semi_axes=(1e7, 1e6, 1e6)), r"semi_axes\[a\] must lie in \[1, 1e\+06\] m"),
    (dict(semi_axes=(100.0, 50.0, 0.5)), r"semi_axes\[c\]"),
    (dict(semi_axes=(5000.0, 50.0, 2.0)), "c / a must be at least 0.001"),
    (dict(semi_axes=(300.0, 200.0)), "three numbers"),
    (dict(semi_axes=300.0), "three numbers"),
    (dict(semi_axes=(300.0, 200.0, None)), r"semi_axes\[c\] must be a real number"),
    (dict(semi_axes=(300.0, True, 100.0)), r"semi_axes\[b\] must be a real number"),
]


@pytest.mark.parametrize("kwargs, match", BAD_ELLIPSOID)
def test_bad_ellipsoid_parameters_name_the_parameter(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Ellipsoid(**kwargs)


def test_ranges_are_the_documented_ones():
    lo, hi = DENSITY_RANGE_KG_M3
    for ok in (lo, 533.0, 7870.0, hi):  # comet 67P's density, iron
        assert Ellipsoid(density=ok).density == ok
    assert Ellipsoid(rotation_period=MIN_ROTATION_PERIOD_S).rotation_period == pytest.approx(MIN_ROTATION_PERIOD_S)
    assert Ellipsoid(rotation_period=math.inf).omega == 0.0 and Ellipsoid(rotation_period=None).omega == 0.0
    assert Ellipsoid(rotation_period=np.float32(3600.0)).rotation_period == pytest.approx(3600.0)
    for a in SIZE_RANGE_M:
        assert Ellipsoid.sphere(a).semi_axes == (a, a, a)
    assert Ellipsoid((1000.0, 100.0, 10.0)).semi_axes[2] == 10.0  # the flattened body of issue #17: legal
    with pytest.raises(ValueError, match="mean_radius"):
        Ellipsoid.from_shape_ratio((2, 1, 1), mean_radius=0.1)
    with pytest.raises(ValueError, match="ratio"):
        Ellipsoid.from_shape_ratio((2, 1, -1), mean_radius=265.0)
    with pytest.raises(ValueError, match=r"ratio\[1\] must be a real number"):
        Ellipsoid.from_shape_ratio((2, "1", 1), mean_radius=265.0)


BAD_POLYHEDRON = [
    (dict(density=0.5), "density"),
    (dict(rotation_period=1e-300), "rotation_period"),
    (dict(retrograde=None), "retrograde must be True or False"),
    (dict(mean_radius=1e-300), "mean_radius must lie in"),
    (dict(mean_radius=True), "mean_radius must be a real number"),
    (dict(center=1), "center must be True or False"),
    (dict(principal_axes="no"), "principal_axes must be True or False"),
    (dict(repair=0), "repair must be True or False"),
    (dict(check_scale=None), "check_scale must be True or False"),
    (dict(check_self_intersection=1.0), "check_self_intersection must be True or False"),
    (dict(unit="mm"), "unit must be one of"),
    (dict(field="fast"), "field must be 'direct' or 'grid'"),
    (dict(grid=[1, 2]), "grid must be a dict"),
    (dict(field="grid", grid={"spacing": 10.0, "resolution": 3}), r"grid: unknown option\(s\) \['resolution'\]"),
    (dict(grid={"colour": 3}), "unknown option"),  # checked even on the direct field, for a later with_field
    (dict(field="grid", grid={"spacing": "10"}), r"grid\['spacing'\] must be a real number"),
    (dict(field="grid", grid={"max_height": True}), r"grid\['max_height'\] must be a real number"),
    (dict(field="grid", grid={"verify_points": 1.5}), r"grid\['verify_points'\] must be an integer"),
    (dict(field="grid", grid={"cache": "no"}), r"grid\['cache'\] must be True or False"),
    (dict(field="grid", grid={"spacing": -4.0}), "spacing must be a finite number > 0"),  # its range, by resolved()
    (dict(field="grid", grid={"spacing": 1e4}), "spacing must be below the bounding radius"),
    (dict(name=3), "name must be a string"),
]


@pytest.mark.parametrize("kwargs, match", BAD_POLYHEDRON)
def test_bad_polyhedron_parameters_are_refused_before_any_build(cube_mesh, no_compiled_code, kwargs, match):
    v, f = cube_mesh
    with pytest.raises(ValueError, match=match):
        Polyhedron(v, f, **kwargs)


def test_from_trimesh_wants_a_mesh(no_compiled_code):
    with pytest.raises(ValueError, match="mesh must be a trimesh.Trimesh"):
        Polyhedron.from_trimesh("castalia.obj")


def test_bad_embedded_and_config_parameters(no_compiled_code):
    with pytest.raises(ValueError, match="rotation_period"):
        embedded_irregular(rotation_period=1e-300)
    with pytest.raises(ValueError, match="mean_radius"):
        embedded_irregular(mean_radius=-265.0)
    for spec, match in [
        ({"kind": "ellipsoid", "nominal": True, "rotation_period": 1e-300}, "rotation_period"),
        ({"kind": "ellipsoid", "nominal": True, "rotation_period_hours": -19.0}, "rotation_period_hours"),
        ({"kind": "ellipsoid", "nominal": True, "rotation_period_hours": True}, "rotation_period_hours"),
        ({"kind": "ellipsoid", "nominal": True, "density": True}, "density"),
        ({"kind": "ellipsoid", "nominal": True, "density": 3.0}, r"density must lie in \[100, 25000\]"),
        ({"kind": "ellipsoid", "nominal": True, "retrograde": "yes"}, "retrograde"),
        ({"kind": "ellipsoid", "nominal": 1}, "nominal"),
        ({"kind": "ellipsoid", "semi_axes": [300, True, 100]}, "semi_axes"),
        ({"kind": "ellipsoid", "shape_ratio": [2, 1, 1], "mean_radius": 1e9}, "mean_radius must lie in"),
        ({"kind": "embedded_irregular", "subdivisions": 3.0}, "subdivisions"),
        ({"kind": "embedded_irregular", "subdivisions": True}, "subdivisions"),
        ({"kind": "polyhedron", "path": "x.obj", "repair": "no"}, "repair"),
    ]:
        with pytest.raises(ValueError, match=match):
            load_body(spec)
    # a YAML 1.1 exponent without a dot is a string to PyYAML; it still means the number
    assert load_body({"kind": "ellipsoid", "nominal": True, "density": "3e3"}).density == 3000.0


# --- points and angles --------------------------------------------------------------------------------------------


def test_normal_at_the_centre_is_named():
    """Issue #17: ``body.normal([0, 0, 0])`` raised a bare ZeroDivisionError from the compiled code."""
    b = Ellipsoid.nominal()
    with pytest.raises(ValueError, match="centre of the ellipsoid"):
        b.normal([0, 0, 0])
    with pytest.raises(ValueError, match=r"points\[1\] .* centre"):
        b.normal([[300.0, 0.0, 0.0], [1e-200, 0.0, 0.0]])  # the gradient x / a^2 underflows to zero there
    # one step away from the underflow the normal is the exact gradient direction, +x
    np.testing.assert_allclose(b.normal([1e-100, 0.0, 0.0]), [1.0, 0.0, 0.0], rtol=1e-15, atol=0)


@pytest.mark.parametrize("method", ["acceleration", "potential", "surface_function", "normal", "effective_gravity",
                                    "surface_velocity", "centrifugal_acceleration", "is_inside"])
@pytest.mark.parametrize("points, match", [
    ([np.nan, 0.0, 300.0], "finite"),
    ([1e154, 0.0, 0.0], r"within 1e\+12 m"),  # gave NaN gravity
    ([[1.0, 2.0]], r"shape \(3,\) or \(N, 3\)"),
    (5.0, r"shape \(3,\) or \(N, 3\)"),
    ([[1.0, 2.0, 3.0], [1.0, 2.0]], "shape"),
    ([True, False, True], "real numbers"),
    ([1 + 1j, 0.0, 0.0], "real numbers"),
    (["1", "2", "3"], "real numbers"),
    ([None, 0.0, 0.0], "real numbers"),
])
def test_bad_points_are_named_before_compiled_code(no_compiled_code, method, points, match):
    with pytest.raises(ValueError, match=match):
        getattr(Ellipsoid.nominal(), method)(points)


def test_bad_points_on_a_polyhedron(small_irregular, no_compiled_code):
    for method in ("direct_field", "laplacian", "winding_number", "acceleration", "normal"):
        with pytest.raises(ValueError, match="within 1e"):
            getattr(small_irregular, method)([0.0, 0.0, 2.0 * MAX_POINT_DISTANCE_M])
        with pytest.raises(ValueError, match="finite"):
            getattr(small_irregular, method)([np.inf, 0.0, 0.0])
    with pytest.raises(ValueError, match="velocities must have the shape of positions"):
        small_irregular.jacobi_integral(np.zeros((2, 3)) + 300.0, np.zeros((3, 3)))


@pytest.mark.parametrize("lat, lon, match", [
    (np.nan, 0.0, "lat_deg must be finite"),
    (91.0, 0.0, r"lat_deg must lie in \[-90, 90\]"),
    (0.0, 1e20, r"lon_deg must lie in \[-360, 360\]"),
    ([0.0, 10.0, 20.0], [0.0, 10.0], "same shape"),
    ("north", 0.0, "lat_deg must hold real numbers"),
    (0.0, None, "lon_deg must hold real numbers"),
    (0.0, True, "lon_deg must hold real numbers"),
])
def test_bad_latitudes_and_longitudes(small_irregular, no_compiled_code, lat, lon, match):
    for body in (Ellipsoid.nominal(), small_irregular):
        with pytest.raises(ValueError, match=match):
            body.surface_point(lat, lon)
        with pytest.raises(ValueError, match=match):
            site_properties(body, lat, lon)


def test_longitudes_in_either_convention_and_broadcast_shapes(small_irregular):
    for body in (Ellipsoid.nominal(), small_irregular):
        p1, n1 = body.surface_point(10.0, -90.0)
        p2, n2 = body.surface_point(10.0, 270.0)
        np.testing.assert_allclose(p1, p2, rtol=0, atol=1e-9 * body.bounding_radius)
        grid_p, grid_n = body.surface_point(np.array([[0.0], [30.0]]), np.array([[0.0, 90.0, 180.0]]))
        assert grid_p.shape == (2, 3, 3) and grid_n.shape == (2, 3, 3)
        np.testing.assert_allclose(grid_p[1, 1], body.surface_point(30.0, 90.0)[0], rtol=1e-12)


def test_frames_and_angles_of_degenerate_vectors():
    with pytest.raises(ValueError, match="normal must be non-zero"):
        local_frame([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="centre of mass, which has no latitude"):
        lat_lon_of([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    e, n, u = local_frame([0.0, 0.0, 2.0])  # the pole: east is +y by the documented convention
    np.testing.assert_array_equal(e, [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(u, [0.0, 0.0, 1.0])


def test_bounded_lattices_and_paths():
    with pytest.raises(ValueError, match="n must be an integer in"):
        fibonacci_directions(MAX_SITES + 1)
    with pytest.raises(ValueError, match="n must be an integer in"):
        fibonacci_directions(10**12)
    b = Ellipsoid.nominal()
    p, _ = b.surface_point(0.0, 0.0)
    q, _ = b.surface_point(0.0, 179.0)
    with pytest.raises(ValueError, match=r"max_segment_angle must lie in \[1e-06, 0.5\] rad"):
        surface_distance(b, p, q, max_segment_angle=1e-300)
    with pytest.raises(ValueError, match="max_segment_angle must be a real number"):
        surface_distance(b, p, q, max_segment_angle="0.01")
    with pytest.raises(ValueError, match="max_segments must be an integer in"):
        surface_distance(b, p, q, max_segments=10**12)
