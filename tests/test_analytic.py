"""The paper's closed-form theory, eqs. (5)-(14)."""

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from tmgym import analytic

H, G = 100.0, 0.222e-3


@pytest.mark.parametrize("e", [0.05, 0.1, 0.3, 0.5, 0.9])
def test_eq13_and_eq14(e):
    v = analytic.optimal_release_speed(H, G, e)
    t = analytic.optimal_settling_time(H, G, e)
    assert v * 100 == pytest.approx(10.5 * (1 - e) / np.sqrt(e), rel=5e-3)  # cm/s
    assert t / 60 == pytest.approx(31.6 * np.sqrt(e) / (1 - e), rel=5e-3)  # min


@pytest.mark.parametrize("e", [0.05, 0.1, 0.5])
def test_eq11_minimises_eq10(e):
    best = minimize_scalar(lambda v: analytic.settling_time(v, H, G, e), bounds=(0.0, 2.0), method="bounded",
                           options={"xatol": 1e-10})
    assert best.x == pytest.approx(analytic.optimal_release_speed(H, G, e), rel=1e-5)
    assert best.fun == pytest.approx(analytic.optimal_settling_time(H, G, e), rel=1e-10)


def test_eq5_and_eq6_are_constant_acceleration_kinematics():
    v = 0.2
    t0 = analytic.first_impact_time(v, H, G)
    assert v * t0 + 0.5 * G * t0**2 == pytest.approx(H, rel=1e-12)
    assert analytic.impact_speed(v, H, G) == pytest.approx(v + G * t0, rel=1e-12)


def test_eq10_is_the_sum_of_the_hops():
    v, e = 0.15, 0.3
    v0 = analytic.impact_speed(v, H, G)
    hops = sum(2 * e**k * v0 / G for k in range(1, 200))
    assert analytic.settling_time(v, H, G, e) == pytest.approx(analytic.first_impact_time(v, H, G) + hops, rel=1e-12)


@pytest.mark.parametrize("bad", [dict(e=1.0), dict(e=-0.1), dict(g=0.0), dict(h=-1.0)])
def test_bad_input(bad):
    args = dict(h=H, g=G, e=0.1)
    args.update(bad)
    with pytest.raises(ValueError, match=list(bad)[0]):
        analytic.optimal_release_speed(**args)
