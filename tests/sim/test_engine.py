"""The simulator against invariants, analytic limits and its own convergence."""

import math

import numpy as np
import pytest

from tmgym import analytic
from tmgym.bodies import Ellipsoid
from tmgym.sim import simulate, simulate_batch

E = 0.1


@pytest.fixture(scope="module")
def nominal():
    return Ellipsoid.nominal()


def _optimal_release(body, lat, lon, e=E, h=100.0):
    p, n = body.surface_point(lat, lon)
    g = -n @ body.effective_gravity(p)
    v = analytic.optimal_release_speed(h, g, e)
    return p + h * n, -v * n


def test_jacobi_integral_is_conserved_in_flight(nominal):
    """One hour of free flight: 1/2 v^2 - 1/2 w^2 (x^2+y^2) - U stays put to 1e-8 of U."""
    p, n = nominal.surface_point(20.0, 30.0)
    r = simulate(nominal, p + 3000.0 * n, np.array([0.02, 0.05, 0.0]), E, max_time=3600.0,
                 record_trajectory=True)
    assert r.status == "timeout" and r.n_impacts == 0 and r.final_time == pytest.approx(3600.0)
    t, states = r.trajectory
    ok = np.isfinite(states[:, 3])  # step ends carry velocities; interior dense samples do not
    assert ok.sum() > 10
    jac = nominal.jacobi_integral(states[ok, :3], states[ok, 3:])
    u = nominal.potential(states[ok, :3])
    assert np.max(np.abs(jac - jac[0]) / u) < 1e-8


def test_jacobi_integral_changes_only_at_impacts(nominal):
    pos, vel = _optimal_release(nominal, 10.0, 60.0, e=0.5)
    r = simulate(nominal, pos, vel, 0.5)
    assert r.status == "settled" and r.n_impacts >= 3
    j_prev = nominal.jacobi_integral(pos, vel)
    for imp in r.impacts:
        j_in = nominal.jacobi_integral(imp.point, imp.velocity_in)
        assert abs(j_in - j_prev) < 1e-8 * nominal.potential(imp.point)
        j_prev = nominal.jacobi_integral(imp.point, imp.velocity_out)


@pytest.mark.parametrize("e", [0.0, 0.1, 0.5, 0.8])
def test_energy_lost_at_each_impact(nominal, e):
    pos, vel = _optimal_release(nominal, -25.0, -70.0, e=max(e, 0.05))
    vel = vel + np.array([0.01, -0.02, 0.005])
    r = simulate(nominal, pos, vel, e)
    assert r.n_impacts >= 1
    for imp in r.impacts:
        vn = imp.normal @ imp.velocity_in
        lost = 0.5 * imp.velocity_in @ imp.velocity_in - 0.5 * imp.velocity_out @ imp.velocity_out
        assert lost == pytest.approx(0.5 * (1 - e * e) * vn * vn, rel=1e-12, abs=1e-18)
        # the normal is the body's outward normal at the impact point, located to the impact tolerance (1e-9 m;
        # the altitude-like surface function never exceeds the distance)
        np.testing.assert_allclose(imp.normal, nominal.normal(imp.point), atol=1e-12)
        assert abs(nominal.surface_function(imp.point)) < 1e-9


def test_settling_time_on_slow_sphere_matches_eq10():
    sphere = Ellipsoid.sphere(265.0, density=3000.0, rotation_period=1e4 * 3600.0)
    h = 1.0
    for e in (0.1, 0.3, 0.6):
        p, n = sphere.surface_point(12.0, 34.0)
        g = -n @ sphere.effective_gravity(p)
        v = analytic.optimal_release_speed(h, g, e)
        r = simulate(sphere, p + h * n, -v * n, e, scale_height=1e-4)
        assert r.status == "settled"
        assert r.settling_time == pytest.approx(analytic.settling_time(v, h, g, e), rel=5e-3)
        # with no lateral velocity it comes to rest where it first landed (up to ~0.1 mm of Coriolis drift)
        np.testing.assert_allclose(r.final_position, r.first_impact, atol=1e-3)


def test_settling_time_converges_with_tolerance(nominal):
    pos, vel = _optimal_release(nominal, 5.0, 45.0)
    ref = simulate(nominal, pos, vel, E, rtol=1e-9)
    half = simulate(nominal, pos, vel, E, rtol=5e-10)
    assert abs(half.settling_time / ref.settling_time - 1) < 1e-4
    np.testing.assert_allclose(half.final_position, ref.final_position, atol=1e-3)


def test_batch_agrees_with_single_calls(nominal):
    rng = np.random.default_rng(7)
    pos0, vel0 = _optimal_release(nominal, 0.0, 45.0)
    n = 24
    pos = pos0 + rng.normal(0, 10.0, (n, 3))
    vel = vel0 + rng.normal(0, 0.01, (n, 3))
    e = rng.uniform(0.05, 0.5, n)
    batch = simulate_batch(nominal, pos, vel, e)
    for i in range(n):
        single = simulate(nominal, pos[i], vel[i], float(e[i]))
        assert single.status == batch.status[i]
        assert single.settling_time == batch.settling_time[i]
        assert single.n_impacts == batch.n_impacts[i]
        np.testing.assert_array_equal(single.final_position, batch.final_position[i])
        np.testing.assert_array_equal(single.first_impact, batch.first_impact[i])


def test_settling_rule_and_final_point(nominal):
    pos, vel = _optimal_release(nominal, 30.0, -60.0)
    r = simulate(nominal, pos, vel, E, scale_height=0.02)
    last = r.impacts[-1]
    vn_out = last.normal @ last.velocity_out
    gn = -last.normal @ nominal.effective_gravity(last.point)
    assert vn_out**2 / (2 * gn) < 0.02
    for imp in r.impacts[:-1]:  # every earlier rebound was still above the scale height
        assert (imp.normal @ imp.velocity_out) ** 2 / (2 * (-imp.normal @ nominal.effective_gravity(imp.point))) >= 0.02
    assert r.settling_time == pytest.approx(last.time + 2 * vn_out / (gn * (1 - E)), rel=1e-12)
    np.testing.assert_array_equal(r.final_position, last.point)
    vt = last.velocity_out - vn_out * last.normal
    assert r.final_tangential_speed == pytest.approx(np.linalg.norm(vt), rel=1e-12)


def test_zero_restitution_settles_at_first_impact(nominal):
    p, n = nominal.surface_point(0.0, 90.0)
    r = simulate(nominal, p + 50 * n, -0.1 * n, 0.0)
    assert r.status == "settled" and r.n_impacts == 1
    assert r.settling_time == pytest.approx(r.first_impact_time)


def test_escape_and_return(nominal):
    p, n = nominal.surface_point(0.0, 0.0)
    v_esc = math.sqrt(2 * nominal.gm / np.linalg.norm(p))
    fast = simulate(nominal, p + 1.0 * n, 3 * v_esc * n, E)
    assert fast.status == "escaped"
    assert np.linalg.norm(fast.final_position) > 10 * nominal.bounding_radius
    slow = simulate(nominal, p + 1.0 * n, 0.3 * v_esc * n, E)
    assert slow.status == "settled"


def test_friction_slide_matches_coulomb_on_a_slow_sphere():
    """A grazing landing with mu > 0 slides v^2 / (2 mu g) before stopping."""
    sphere = Ellipsoid.sphere(265.0, density=3000.0, rotation_period=1e4 * 3600.0)
    p, n = sphere.surface_point(0.0, 0.0)
    east = np.array([0.0, 1.0, 0.0])
    mu = 0.5
    r = simulate(sphere, p + 0.01 * n, 0.02 * east - 1e-4 * n, 0.0, friction=mu)
    assert r.status == "settled"
    imp = r.impacts[0]
    vt = np.linalg.norm(imp.velocity_out - (imp.normal @ imp.velocity_out) * imp.normal)
    vn = -(imp.normal @ imp.velocity_in)
    vt_in = np.linalg.norm(imp.velocity_in - (imp.normal @ imp.velocity_in) * imp.normal)
    assert vt == pytest.approx(vt_in - mu * vn, rel=1e-9)  # the impact's Coulomb impulse
    g = np.linalg.norm(sphere.acceleration(p))
    assert r.sliding_distance == pytest.approx(vt**2 / (2 * mu * g), rel=0.02)
    assert r.sliding_time == pytest.approx(vt / (mu * g), rel=0.02)
    assert r.final_tangential_speed == 0.0
    assert abs(sphere.surface_function(r.final_position)) < 1e-6


def test_friction_shortens_travel(nominal):
    pos, vel = _optimal_release(nominal, 0.0, 45.0, e=0.3)
    vel = vel + np.array([0.0, 0.0, 0.03])
    free = simulate(nominal, pos, vel, 0.3)
    rough = simulate(nominal, pos, vel, 0.3, friction=0.8)
    d_free = np.linalg.norm(free.final_position - free.first_impact)
    d_rough = np.linalg.norm(rough.final_position - rough.first_impact)
    assert rough.status == "settled" and d_rough < d_free


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(restitution=1.0), "restitution"),
        (dict(restitution=-0.1), "restitution"),
        (dict(restitution=float("nan")), "restitution"),
        (dict(friction=-1.0), "friction"),
        (dict(scale_height=0.0), "scale_height"),
        (dict(max_time=float("inf")), "max_time"),
        (dict(rtol=0.5), "rtol"),
    ],
)
def test_bad_parameters_are_refused(nominal, kwargs, name):
    pos, vel = _optimal_release(nominal, 0.0, 45.0)
    args = dict(restitution=0.1)
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        simulate(nominal, pos, vel, **args)


def test_bad_states_are_refused(nominal):
    pos, vel = _optimal_release(nominal, 0.0, 45.0)
    with pytest.raises(ValueError, match="position"):
        simulate(nominal, np.array([np.nan, 0.0, 0.0]), vel)
    with pytest.raises(ValueError, match="velocities"):
        simulate_batch(nominal, pos[None], np.array([[0.0, np.inf, 0.0]]))
    with pytest.raises(ValueError, match=r"positions\[1\].*inside"):
        simulate_batch(nominal, np.stack([pos, np.zeros(3)]), np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"positions\[0\].*inside"):  # one release: checked in the run's own call
        simulate(nominal, 0.5 * pos / np.linalg.norm(pos) * min(nominal.semi_axes), vel)
    with pytest.raises(ValueError, match="shape"):
        simulate_batch(nominal, np.zeros((2, 2)), np.zeros((2, 2)))


def test_no_call_can_hang(nominal):
    pos, _ = _optimal_release(nominal, 0.0, 45.0)
    # dropped from rest its Jacobi integral is below the synchronous-orbit value: it can never escape,
    # and a near-elastic marker with a tiny scale height would bounce (almost) for ever
    r = simulate(nominal, pos, np.zeros(3), 0.999, scale_height=1e-12, max_steps=500)
    assert r.status == "budget" and r.n_steps == 500
    r = simulate(nominal, pos, np.zeros(3), 0.5, max_time=60.0)
    assert r.status == "timeout" and r.final_time == pytest.approx(60.0)


def test_threads_do_not_change_results(nominal):
    rng = np.random.default_rng(3)
    pos0, vel0 = _optimal_release(nominal, -20.0, 120.0)
    pos = pos0 + rng.normal(0, 10.0, (64, 3))
    vel = vel0 + rng.normal(0, 0.01, (64, 3))
    one = simulate_batch(nominal, pos, vel, 0.2, n_threads=1)
    many = simulate_batch(nominal, pos, vel, 0.2, n_threads=4)
    np.testing.assert_array_equal(one.settling_time, many.settling_time)
    np.testing.assert_array_equal(one.final_position, many.final_position)
    np.testing.assert_array_equal(one.impacts[:, :3], many.impacts[:, :3])


def test_recorded_trajectory_follows_the_flight(nominal):
    pos, vel = _optimal_release(nominal, 0.0, 45.0)
    r = simulate(nominal, pos, vel, E, record_trajectory=True)
    t, states = r.trajectory
    assert np.all(np.diff(t) >= 0) and t[0] == 0.0 and t[-1] == pytest.approx(r.impacts[-1].time)
    np.testing.assert_array_equal(states[0, :3], pos)
    assert np.all(nominal.surface_function(states[:, :3]) > -1e-6)  # never inside the body
    for imp in r.impacts:  # every impact point is on the recorded path
        assert np.min(np.linalg.norm(states[:, :3] - imp.point, axis=1)) < 1e-6


@pytest.mark.parametrize("which", ["ellipsoid", "polyhedron"])
def test_surface_function_never_grows_faster_than_distance(which):
    """The engine rules out a crossing inside a step when g0 + g1 >= the step's travel; that needs the surface
    function to be 1-Lipschitz. Checked on random pairs of nearby points (an elongated ellipsoid, where the
    altitude-like function is furthest from a distance, and the embedded polyhedron)."""
    from tmgym.bodies import embedded_irregular

    body = Ellipsoid((600.0, 250.0, 120.0)) if which == "ellipsoid" else embedded_irregular(subdivisions=2)
    rng = np.random.default_rng(9)
    d = rng.normal(size=(4000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p = d * body.bounding_radius * rng.uniform(0.3, 1.5, (4000, 1))
    q = p + rng.normal(scale=5.0, size=p.shape)
    gap = np.abs(body.surface_function(p) - body.surface_function(q))
    step = np.linalg.norm(p - q, axis=1)
    assert np.all(gap <= step * (1.0 + 1e-12))
    assert np.max(gap / step) > 0.5  # and the bound is not vacuous


def test_single_and_batch_runs_share_one_compiled_engine():
    """The engine is specialised on array layouts: a single release and a batch must reach it with the same
    types (else every body kind compiles the whole engine twice, ~20 s each on a fresh machine)."""
    import numba

    from tmgym.sim import engine

    body = Ellipsoid.nominal()
    p, n = body.surface_point(0.0, 45.0)
    simulate(body, p + 100.0 * n, -0.1 * n)
    simulate_batch(body, np.stack([p + 100.0 * n] * 3), np.stack([-0.1 * n] * 3), n_threads=1)
    model = numba.typeof(body.kernel_model())
    specialisations = [s for s in engine.run_range.signatures if s[0] == model]
    assert len(specialisations) == 1, [str(s) for s in specialisations]
