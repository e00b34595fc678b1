"""Drop-test tools: the spring ejector against an integrated spring, the restitution estimator on synthetic tracks."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tmgym.marker.droptest import estimate_restitution, spring_compression_for_speed, spring_ejection_speed


def test_spring_speed_matches_integrated_spring():
    k, m, x1, x0 = 120.0, 0.45, 0.03, 0.005
    # m x'' = -k x from the lower stopper (deflection x1, at rest) until the deflection is x0.
    hit = lambda t, y: y[0] - x0  # noqa: E731
    hit.terminal = True
    sol = solve_ivp(lambda t, y: [y[1], -k / m * y[0]], (0, 10), [x1, 0.0], events=hit, rtol=1e-11, atol=1e-14)
    v_ode = abs(sol.y_events[0][0][1])
    v = spring_ejection_speed(k, m, x1, x0)
    assert v == pytest.approx(v_ode, rel=1e-8)
    # Eq. (19): kinetic plus remaining spring energy equals the stored energy.
    assert 0.5 * m * v**2 + 0.5 * k * x0**2 == pytest.approx(0.5 * k * x1**2, rel=1e-14)
    assert spring_compression_for_speed(v, k, m, x0) == pytest.approx(x1, rel=1e-14)


def test_spring_for_the_paper_impact_speed():
    # 30 cm/s from a 0.5 kg plate+marker with a 50 N/m spring released to zero deflection: x1 = v sqrt(m/k).
    assert spring_compression_for_speed(0.30, 50.0, 0.5, 0.0) == pytest.approx(0.30 * math.sqrt(0.5 / 50.0))


@pytest.mark.parametrize("args, name", [((0.0, 1.0, 0.1, 0.0), "spring_constant"), ((1.0, -1.0, 0.1, 0.0), "mass"),
                                        ((1.0, 1.0, 0.1, 0.2), "x_released"), ((1.0, 1.0, float("nan"), 0.0),
                                                                               "x_compressed")])
def test_spring_bad_input(args, name):
    with pytest.raises(ValueError, match=name):
        spring_ejection_speed(*args)


def synthetic_track(rng, e, v_in=-0.30, t_c=3.1, n=240, duration=8.0, noise=1e-3, n_bad=0):
    """Marker approaching a plate at v_in (m/s), rebounding at -e v_in, tracked with Gaussian noise and some
    gross tracking errors of 2-10 cm."""
    t = np.linspace(0.0, duration, n)
    x = 0.05 + np.where(t < t_c, v_in * (t - t_c), -e * v_in * (t - t_c)) + rng.normal(0.0, noise, n)
    bad = rng.choice(n, n_bad, replace=False)
    x[bad] += rng.choice([-1.0, 1.0], n_bad) * rng.uniform(0.02, 0.1, n_bad)
    return t, x, bad


def test_exact_track_gives_exact_answer():
    t = np.linspace(0, 8, 81)
    x = np.where(t < 3.05, -0.3 * (t - 3.05), 0.012 * (t - 3.05))
    est = estimate_restitution(t, x)
    assert est.restitution == pytest.approx(0.04, rel=1e-8)
    assert est.impact_time == pytest.approx(3.05, abs=1e-8)


@pytest.mark.parametrize("e, n_bad", [(0.017, 8), (0.3, 0)])
def test_estimator_is_within_its_stated_uncertainty(e, n_bad):
    rng = np.random.default_rng(42)
    z, flagged = [], []
    for _ in range(60):
        t, x, bad = synthetic_track(rng, e, n_bad=n_bad)
        est = estimate_restitution(t, x)
        z.append((est.restitution - e) / est.restitution_sigma)
        flagged.append(np.all(~est.inliers[bad]))
        assert est.noise_sigma == pytest.approx(1e-3, rel=0.25)
    z = np.array(z)
    # A calibrated 1-sigma: about 95 % within 2 sigma (binomial: >= 53 of 60 is > 3 sd below the mean
    # of 57.2), and the spread of the normalised errors close to 1.
    assert (np.abs(z) < 2.0).sum() >= 53
    assert 0.7 < z.std() < 1.35 and abs(z.mean()) < 0.5
    assert all(flagged)  # every gross error was found


def test_known_impact_time_is_used():
    rng = np.random.default_rng(3)
    t, x, _ = synthetic_track(rng, 0.1)
    est = estimate_restitution(t, x, impact_time=3.1)
    assert est.impact_time == 3.1 and est.impact_time_sigma == 0.0
    assert abs(est.restitution - 0.1) < 3 * est.restitution_sigma


@pytest.mark.parametrize("kwargs, match", [
    (dict(times=np.arange(5.0), positions=np.arange(5.0)), "at least"),
    (dict(times=np.arange(10.0), positions=np.arange(9.0)), "equal length"),
    (dict(times=np.arange(10.0)[::-1], positions=np.arange(10.0)), "increasing"),
    (dict(times=np.arange(10.0), positions=np.full(10, np.nan)), "finite"),
    (dict(times=np.arange(10.0), positions=np.abs(np.arange(10.0) - 5), impact_time=0.5), "impact_time"),
])
def test_estimator_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        estimate_restitution(**kwargs)
