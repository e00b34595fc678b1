"""Marker flights over irregular bodies through the simulator, against independent references.

Castalia on the direct sum: the Jacobi integral between impacts, impacts on the mesh at the documented impact
tolerance, and the first two impacts against scipy's DOP853 (tmgym.sim.reference). The shipped body on its
shipped precomputed field: the same flights as on the direct sum, within what the field's documented error
allows.
"""


import numpy as np
import pytest

from tmgym.bodies import Polyhedron, site_properties
from tmgym.sim import simulate
from tmgym.sim.reference import simulate_reference
from body_helpers import shape

#: simulate's default impact tolerance (m): an impact is located this close to the surface
IMPACT_TOLERANCE_M = 1e-9
#: docs/benchmarks.md ("Simulator core"): at the default rtol 1e-9 the final position is within 3 um of a run at
#: rtol 1e-12
DOC_POSITION_ACCURACY_M = 3e-6
#: README: the shipped field's max relative error of g where a marker flies; docs/benchmarks.md: of U
README_G_ERROR = 7e-5
DOC_U_ERROR = 1.6e-6
HEIGHT_M = 100.0


@pytest.fixture(scope="module")
def castalia():
    return Polyhedron.from_file(shape("castalia.obj"), unit="km", density=3000.0, rotation_period=19 * 3600.0,
                                mean_radius=265.0)


def _release(body, lat=10.0, lon=80.0, height=HEIGHT_M, speed=0.3):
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
    # impacts are located on the mesh, at the documented impact tolerance
    for imp in r.impacts:
        assert abs(castalia.surface_function(imp.point)) <= IMPACT_TOLERANCE_M


def test_impacts_on_the_direct_field_match_scipy(castalia):
    """The engine at its default tolerance against scipy's DOP853 at rtol 1e-10 with a surface event (an
    independent integrator and event locator on the same field): the first two impacts, to the documented
    accuracy of a position."""
    p0, v0 = _release(castalia)
    r = simulate(castalia, p0, v0, restitution=0.5, max_time=3600.0)
    ref = simulate_reference(castalia, p0, v0, restitution=0.5, max_time=3600.0, max_impacts=2)
    assert r.n_impacts >= 2 and len(ref["impacts"]) == 2
    for imp, (t_ref, x_ref, _, _) in zip(r.impacts[:2], ref["impacts"]):
        assert np.linalg.norm(imp.point - x_ref) < DOC_POSITION_ACCURACY_M
        assert imp.time == pytest.approx(t_ref, rel=1e-8)
    np.testing.assert_allclose(r.first_impact, ref["impacts"][0][1], rtol=0, atol=DOC_POSITION_ACCURACY_M)


@pytest.mark.parametrize("lat, lon", [(10.0, 80.0), (-30.0, 10.0), (45.0, -120.0)])
def test_flights_on_the_shipped_field_follow_the_direct_sum(shipped_embedded_field, lat, lon):
    """A fall from 100 m on the shipped field lands where it lands on the direct sum, to what the field's
    documented error allows: a relative error eps of g displaces a fall of height h by at most ~eps h (the
    displacement 1/2 dg t^2 with 1/2 g t^2 <= h), twice that for the impact's slide along a sloping surface.
    The Jacobi integral holds to the interpolant's documented error of U (it jumps at cell faces only)."""
    gridded = shipped_embedded_field
    direct = gridded.with_field("direct")
    p0, v0 = _release(direct, lat, lon)
    r = simulate(gridded, p0, v0, restitution=0.5, record_trajectory=True, max_time=3600.0)
    rd = simulate(direct, p0, v0, restitution=0.5, max_time=3600.0)
    assert r.status == rd.status and r.n_impacts == rd.n_impacts >= 1
    assert np.linalg.norm(r.first_impact - rd.first_impact) < 2.0 * README_G_ERROR * HEIGHT_M
    assert abs(direct.surface_function(r.first_impact)) <= IMPACT_TOLERANCE_M  # the grid locates it on the mesh
    drift, n_seg = _jacobi_drift(gridded, r)
    u_scale = np.max(np.abs(gridded.potential(r.trajectory[1][:, :3])))
    c_scale = np.max(np.abs(gridded.jacobi_integral(p0, v0)))
    assert n_seg >= 1 and drift < 2.0 * DOC_U_ERROR * u_scale / c_scale + 1e-8
