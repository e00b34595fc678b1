"""Property-based checks (Hypothesis) of body construction and surface geometry over the documented ranges.

Any value inside a documented range builds a body that keeps it; any value outside, or of the wrong type, is a
ValueError naming the parameter. On random ellipsoids, surface points lie on the surface and round-trip their
latitude and longitude.
"""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tmgym.bodies import Ellipsoid
from tmgym.bodies.base import DENSITY_RANGE_KG_M3, MIN_ROTATION_PERIOD_S, SIZE_RANGE_M
from tmgym.bodies.ellipsoid import MIN_AXIS_RATIO

FAST = settings(max_examples=60, deadline=None)
not_real = st.one_of(st.none(), st.booleans(), st.text(max_size=4), st.complex_numbers(allow_nan=False),
                     st.lists(st.floats(), max_size=2))


def _raises_naming(name, **kwargs):
    try:
        Ellipsoid(**kwargs)
    except ValueError as exc:
        return name in str(exc)
    return False


@FAST
@given(density=st.floats(*DENSITY_RANGE_KG_M3), period=st.floats(MIN_ROTATION_PERIOD_S, 1e9),
       retrograde=st.booleans())
def test_values_in_range_are_kept(density, period, retrograde):
    b = Ellipsoid(density=density, rotation_period=period, retrograde=retrograde)
    assert b.density == density and b.retrograde == retrograde
    assert math.isclose(b.rotation_period, period, rel_tol=1e-15)
    assert math.copysign(1.0, b.omega) == (-1.0 if retrograde else 1.0)


@FAST
@given(bad=st.one_of(st.floats(max_value=DENSITY_RANGE_KG_M3[0], exclude_max=True),
                     st.floats(min_value=DENSITY_RANGE_KG_M3[1], exclude_min=True), not_real))
def test_density_outside_its_range_is_named(bad):
    assert _raises_naming("density", density=bad)


@FAST
@given(bad=st.one_of(st.floats(max_value=MIN_ROTATION_PERIOD_S, exclude_max=True), st.just(-math.inf),
                     st.just(math.nan), not_real.filter(lambda v: v is not None)))
def test_period_outside_its_range_is_named(bad):
    assert _raises_naming("rotation_period", rotation_period=bad)


@FAST
@given(a=st.floats(*SIZE_RANGE_M), b_frac=st.floats(0.0, 1.0), c_frac=st.floats(0.0, 1.0),
       lat=st.floats(-90.0, 90.0), lon=st.floats(-360.0, 360.0))
def test_surface_points_of_random_ellipsoids(a, b_frac, c_frac, lat, lon):
    c_min = max(SIZE_RANGE_M[0], MIN_AXIS_RATIO * a)
    b = c_min + b_frac * (a - c_min)
    c = c_min + c_frac * (b - c_min)
    body = Ellipsoid((a, b, c), rotation_period=None)
    p, n = body.surface_point(lat, lon)
    assert abs(body.surface_function(p)) <= 1e-12 * a
    assert abs(np.linalg.norm(n) - 1.0) < 1e-12 and n @ p > 0.0
    np.testing.assert_allclose(body.normal(p), n, rtol=0, atol=1e-12)
    la, lo = body.lat_lon(p)
    assert abs(la - lat) < 1e-9
    if abs(lat) < 90.0 - 1e-6:  # longitude is undefined at the poles
        assert abs((lo - lon + 180.0) % 360.0 - 180.0) < 1e-9 / math.cos(math.radians(lat))
