"""Retrograde spin (issue #17: it could not be expressed): the mirror image of the prograde body.

Reflecting y -> -y turns a body spinning about +z into its mirror image spinning about -z. So a release over
a prograde body and the mirrored release over the mirrored retrograde body must give mirrored trajectories
(an exact symmetry of the equations of motion, independent of the code), while the same mirrored release over
the prograde body lands elsewhere (the Coriolis force does not mirror): that keeps the check able to fail.
"""

import math

import numpy as np
import pytest

from tmgym.bodies import Ellipsoid, Polyhedron, embedded_irregular, load_body, site_properties
from tmgym.sim import simulate

MIRROR = np.array([1.0, -1.0, 1.0])
PERIOD = 4.0 * 3600.0  # fast enough that the Coriolis drift of a 100 m fall is metres


def _mirrored_polyhedron(body: Polyhedron, **kwargs) -> Polyhedron:
    """The mirror image (y -> -y) of a body-frame mesh; a reflection turns the winding, so the faces flip."""
    return Polyhedron(body.vertices * MIRROR, body.faces[:, ::-1], density=body.density, center=False,
                      principal_axes=False, **kwargs)


def _release(body, lat=25.0, lon=50.0):
    sp = site_properties(body, lat, lon)
    return sp.point[0] + 100.0 * sp.normal[0], -0.05 * sp.normal[0] + 0.02 * sp.east[0]


def _assert_mirrored(a, b, length):
    assert a.status == b.status == "settled"
    assert a.n_impacts == b.n_impacts >= 2
    assert b.settling_time == pytest.approx(a.settling_time, rel=1e-9)
    for x, y in ((a.first_impact, b.first_impact), (a.final_position, b.final_position)):
        np.testing.assert_allclose(y, x * MIRROR, rtol=0, atol=1e-9 * length)
    for ia, ib in zip(a.impacts, b.impacts):
        np.testing.assert_allclose(ib.point, ia.point * MIRROR, rtol=0, atol=1e-9 * length)
        assert ib.time == pytest.approx(ia.time, rel=1e-9)


@pytest.mark.parametrize("kind", ["ellipsoid", "polyhedron"])
def test_retrograde_body_is_the_mirror_image_of_the_prograde_one(kind):
    if kind == "ellipsoid":
        pro = Ellipsoid((500.0, 300.0, 200.0), rotation_period=PERIOD)
        retro = Ellipsoid((500.0, 300.0, 200.0), rotation_period=PERIOD, retrograde=True)
    else:
        pro = embedded_irregular(subdivisions=2, rotation_period=PERIOD)
        retro = _mirrored_polyhedron(pro, rotation_period=PERIOD, retrograde=True)
    assert retro.omega == -pro.omega and retro.rotation_period == pro.rotation_period == PERIOD
    p0, v0 = _release(pro)
    a = simulate(pro, p0, v0, restitution=0.5)
    b = simulate(retro, p0 * MIRROR, v0 * MIRROR, restitution=0.5)
    _assert_mirrored(a, b, pro.bounding_radius)
    # the mirrored release over the prograde body is not the mirror image: Coriolis turns the other way
    c = simulate(pro, p0 * MIRROR, v0 * MIRROR, restitution=0.5)
    assert np.linalg.norm(c.first_impact - a.first_impact * MIRROR) > 1.0


def test_spin_sense_in_the_field_and_the_frame():
    pro = Ellipsoid.nominal()
    retro = Ellipsoid.nominal(retrograde=True)
    p = np.array([[300.0, 50.0, 20.0], [-10.0, 250.0, -80.0]])
    w = 2.0 * math.pi / (19 * 3600.0)
    np.testing.assert_allclose(pro.surface_velocity(p), w * np.stack([-p[:, 1], p[:, 0], 0 * p[:, 0]], 1), rtol=1e-15)
    np.testing.assert_allclose(retro.surface_velocity(p), -pro.surface_velocity(p), rtol=1e-15)
    # centrifugal acceleration and the Jacobi integral depend on omega^2 only
    np.testing.assert_array_equal(retro.effective_gravity(p), pro.effective_gravity(p))
    v = np.array([[0.1, -0.2, 0.05], [0.0, 0.3, 0.0]])
    np.testing.assert_array_equal(retro.jacobi_integral(p, v), pro.jacobi_integral(p, v))
    assert retro.retrograde and not pro.retrograde and not Ellipsoid.sphere().retrograde
    assert "retrograde=True" in repr(retro) and "retrograde" not in repr(pro)
    assert pro.kernel_model().omega == -retro.kernel_model().omega == pytest.approx(w, rel=1e-15)


def test_retrograde_from_configs():
    nominal = load_body("nominal")
    retro = load_body({"kind": "ellipsoid", "nominal": True, "retrograde": True})
    assert retro.omega == -nominal.omega and retro.semi_axes == nominal.semi_axes
    emb = load_body({"kind": "embedded_irregular", "subdivisions": 1, "rotation_period_hours": 8.0,
                     "retrograde": True})
    assert emb.omega == pytest.approx(-2.0 * math.pi / (8.0 * 3600.0), rel=1e-15)
    assert emb.with_field("direct").omega == emb.omega
    rest = load_body({"kind": "ellipsoid", "nominal": True, "rotation_period": None, "retrograde": True})
    assert rest.omega == 0.0 and not rest.retrograde
