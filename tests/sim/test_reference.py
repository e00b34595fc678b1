"""The compiled engine against the independent scipy implementation of the same physics."""

import numpy as np
import pytest

from tmgym import analytic
from tmgym.bodies import Ellipsoid
from tmgym.sim import simulate
from tmgym.sim.reference import simulate_reference


@pytest.mark.parametrize("lat, lon, e", [(0.0, 45.0, 0.1), (40.0, -60.0, 0.5), (-10.0, 170.0, 0.3)])
def test_engine_matches_scipy(lat, lon, e):
    body = Ellipsoid.nominal()
    p, n = body.surface_point(lat, lon)
    g = -n @ body.effective_gravity(p)
    pos = p + 100 * n + np.array([3.0, -2.0, 1.0])
    vel = -analytic.optimal_release_speed(100.0, g, e) * n + np.array([0.004, 0.002, -0.003])
    ours = simulate(body, pos, vel, e, rtol=1e-11)
    ref = simulate_reference(body, pos, vel, e)
    assert ours.status == ref["status"] == "settled"
    assert ours.n_impacts == len(ref["impacts"])
    assert ours.settling_time == pytest.approx(ref["settling_time"], rel=1e-7)
    for mine, theirs in zip(ours.impacts, ref["impacts"]):
        assert mine.time == pytest.approx(theirs[0], rel=1e-8)
        np.testing.assert_allclose(mine.point, theirs[1], atol=1e-4)
        np.testing.assert_allclose(mine.velocity_out, theirs[3], atol=1e-8)
