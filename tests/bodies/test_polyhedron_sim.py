"""Marker flights over Castalia through the simulator: the Jacobi integral between impacts."""


import numpy as np
import pytest

from tmgym.bodies import FieldGridSpec, Polyhedron, site_properties
from tmgym.sim import simulate
from body_helpers import shape




@pytest.fixture(scope="module")
def castalia():
    return Polyhedron.from_file(shape("castalia.obj"), unit="km", density=3000.0, rotation_period=19 * 3600.0,
                                mean_radius=265.0)


def _release(body, lat=10.0, lon=80.0, height=100.0, speed=0.3):
    sp = site_properties(body, lat, lon)
    return sp.point[0] + height * sp.normal[0], -speed * sp.normal[0]


def _jacobi_drift(body, result):
    """Largest relative change of the Jacobi integral within each flight between impacts."""
    t, s = result.trajectory
    ok = np.all(np.isfinite(s), axis=1)  # dense-output samples carry no velocity
    t, s = t[ok], s[ok]
    c = body.jacobi_integral(s[:, :3], s[:, 3:])
    edges = [0.0] + [imp.time for imp in result.impacts] + [np.inf]
    worst = 0.0
    n_seg = 0
    for a, b in zip(edges, edges[1:]):
        m = (t > a + 1e-9) & (t < b - 1e-9)
        if m.sum() >= 3:
            worst = max(worst, np.max(np.abs(c[m] - c[m][0])) / abs(c[m][0]))
            n_seg += 1
    return worst, n_seg


def test_jacobi_integral_between_impacts_direct_field(castalia):
    p0, v0 = _release(castalia)
    r = simulate(castalia, p0, v0, restitution=0.5, record_trajectory=True, max_time=3600.0)
    assert r.n_impacts >= 2
    drift, n_seg = _jacobi_drift(castalia, r)
    assert n_seg >= 2
    assert drift < 1e-8
    # impacts are located on the mesh
    for imp in r.impacts:
        assert abs(castalia.surface_function(imp.point)) < 1e-6


def test_jacobi_integral_with_the_precomputed_field(castalia, tmp_path, monkeypatch):
    monkeypatch.setenv("TMGYM_CACHE_DIR", str(tmp_path))
    body = castalia.with_field("grid", spacing=40.0, near_radius=100.0, max_height=150.0, verify_points=1000)
    err = body.field_grid.errors
    p0, v0 = _release(castalia)
    r = simulate(body, p0, v0, restitution=0.5, record_trajectory=True, max_time=3600.0)
    assert r.n_impacts >= 2
    drift, n_seg = _jacobi_drift(body, r)
    # the interpolant is conservative inside a cell; at cell faces U may jump by its interpolation error
    u_scale = np.max(np.abs(body.potential(r.trajectory[1][:, :3])))
    c_scale = np.max(np.abs(body.jacobi_integral(p0, v0)))
    assert drift < 2.0 * err["u_rel_max"] * u_scale / c_scale + 1e-8
    # and the flight agrees with the direct field's to the field's accuracy over the first fall
    rd = simulate(castalia, p0, v0, restitution=0.5, max_time=3600.0)
    assert np.linalg.norm(r.first_impact - rd.first_impact) < 1e3 * err["g_rel_max"] * 100.0
    assert isinstance(body.field_grid.spec, FieldGridSpec)
