"""Issue #17 (engine): the reproducers of every hang, crash and silent wrong answer, and the budgets.

Each case asserts the numbers against something independent of the engine: a quadrature of the ellipsoid's
defining integrals, energy conservation with scipy's elliptic integrals, the exact distance to a sphere, the
settling rule recomputed from the impact record, a static-equilibrium check of the rest point.
"""

import math

import numpy as np
import pytest
from scipy import integrate, optimize
from scipy.special import elliprd, elliprf

from tmgym.bodies import Ellipsoid, Polyhedron, embedded_irregular
from tmgym.sim import simulate, simulate_batch

@pytest.fixture(scope="module")
def nominal():
    return Ellipsoid.nominal()


# --- the crash: gravity just below the surface of a flattened ellipsoid ----------------------------------------

def _quadrature_gravity(axes, gm, p, lam):
    """g_i = -3/2 GM x_i int_lam^inf du / ((a_i^2 + u) Delta(u)) (MacMillan), by scipy quadrature in
    t = (c^2 + u)^(-1/2), on the finite interval (0, (c^2 + lam)^(-1/2)) with a smooth integrand."""
    a2 = np.asarray(axes, dtype=float) ** 2

    def integrand(t, s):
        u = 1.0 / (t * t) - a2[2]
        return 2.0 / t**3 / ((s + u) * math.sqrt(np.prod(a2 + u))) if t > 0.0 else 0.0

    t0 = 1.0 / math.sqrt(a2[2] + lam)
    return np.array([-1.5 * gm * p[i] * integrate.quad(integrand, 0.0, t0, args=(a2[i],), epsabs=0.0,
                                                       epsrel=1e-13, limit=200)[0] for i in range(3)])


def _largest_root(axes, p):
    """The largest root lambda > -c^2 of sum x_i^2 / (a_i^2 + lambda) = 1 (brentq), or -c^2 if there is none."""
    a2 = np.asarray(axes, dtype=float) ** 2
    f = lambda u: float(np.sum(p * p / (a2 + u)) - 1.0)  # noqa: E731
    lo = -a2[2] * (1.0 - 1e-15)
    if f(lo) <= 0.0:
        return -a2[2]
    return optimize.brentq(f, lo, 1e3 * a2[0] + p @ p, xtol=1e-12, rtol=1e-15)


def test_gravity_of_flattened_ellipsoid_below_its_surface():
    """Ellipsoid((1000, 100, 10)).acceleration([999, 0, 0]) was a ZeroDivisionError (issue #17)."""
    axes = (1000.0, 100.0, 10.0)
    body = Ellipsoid(axes, rotation_period=None)
    c2 = axes[2] ** 2
    points = np.array([
        [999.0, 0.0, 0.0],  # on the focal ellipse, below the tip: the interior field
        [600.0, 50.0, 0.0],  # likewise, off the axis
        [600.0, 50.0, 0.1],  # inside the lens around the focal ellipse (C < 0.01 c^2)
        [999.99, 0.0, 0.0],  # 1 cm below the tip: the continued exterior field (lambda = -20 m^2)
        [0.0, 0.0, 9.5],  # 0.5 m below the pole: continued
        [500.0, 40.0, 7.0],  # just below the surface, off every axis: continued
        [1000.0, 0.0, 0.0],  # the tip
        [1001.0, 0.0, 0.0],  # outside
        [300.0, 90.0, 5.0],  # outside
    ])
    for p in points:
        lam = _largest_root(axes, p)
        if c2 + lam < 0.01 * c2:
            lam = 0.0  # the documented lens: the true interior field
        want = _quadrature_gravity(axes, body.gm, p, lam)
        got = body.acceleration(p)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * np.linalg.norm(want), err_msg=str(p))
    # the nominal (prolate, b = c) body's focal segment, where the continuation diverges
    nominal = Ellipsoid.nominal()
    p = np.array([300.0, 0.0, 0.0])
    np.testing.assert_allclose(nominal.acceleration(p), _quadrature_gravity(nominal.semi_axes, nominal.gm, p, 0.0),
                               rtol=1e-9)
    # finite everywhere in and on the body, the equatorial plane and the axes included
    g = np.linspace(-1.0, 1.0, 21)
    grid = np.stack(np.meshgrid(g * 1000.0, g * 100.0, np.r_[g * 10.0, 0.0]), -1).reshape(-1, 3)
    assert np.all(np.isfinite(body.acceleration(grid))) and np.all(np.isfinite(body.potential(grid)))
    off_centre = np.any(grid != 0.0, axis=1)
    assert np.all(np.isfinite(body.normal(grid[off_centre])))
    with pytest.raises(ValueError, match="centre"):  # the centre has no normal: named, not a ZeroDivisionError
        body.normal([0.0, 0.0, 0.0])


def test_release_onto_the_tip_of_a_flattened_ellipsoid():
    """simulate(b, [1160, 0, 0], [-0.01, 0, 0]) failed the whole batch with a ZeroDivisionError (issue #17)."""
    axes = (1000.0, 100.0, 10.0)
    body = Ellipsoid(axes, rotation_period=None)
    x0, v0 = 1160.0, 0.01
    r = simulate(body, [x0, 0.0, 0.0], [-v0, 0.0, 0.0])
    assert r.status == "settled"
    first = r.impacts[0]
    assert abs(first.point[0] - 1000.0) < 1e-9 and first.point[1] == 0.0 and first.point[2] == 0.0

    def potential(x):  # on the x axis lambda = x^2 - a^2 exactly (scipy's Carlson integrals)
        a2, b2, c2 = (s * s for s in axes)
        lam = x * x - a2
        big_a, big_b, big_c = a2 + lam, b2 + lam, c2 + lam
        return body.gm * (1.5 * elliprf(big_a, big_b, big_c) - 0.5 * x * x * elliprd(big_b, big_c, big_a))

    v_impact = math.sqrt(v0**2 + 2.0 * (potential(1000.0) - potential(x0)))
    assert -first.velocity_in[0] == pytest.approx(v_impact, rel=1e-8)
    batch = simulate_batch(body, [[x0, 0.0, 0.0], [0.0, 0.0, 60.0]], [[-v0, 0.0, 0.0], [0.0, 0.0, -0.01]])
    assert list(batch.status) == ["settled", "settled"]
    np.testing.assert_array_equal(batch.first_impact[0], r.first_impact)


def test_normal_and_distance_at_the_centre():
    """body.normal([0, 0, 0]) was a ZeroDivisionError: the public method names the point (the centre has no
    normal); the surface function there is -c (the nearest surface points are (0, 0, +-c))."""
    body = Ellipsoid((500.0, 300.0, 200.0))
    with pytest.raises(ValueError, match=r"points\[0\] = \[0.0, 0.0, 0.0\] is at the centre"):
        body.normal([0.0, 0.0, 0.0])
    assert body.surface_function([0.0, 0.0, 0.0]) == pytest.approx(-200.0)


# --- grazing impacts: located to the impact tolerance, or none where the path stays outside --------------------

#: near-tangential releases 85 and 11 um above a 3138.5 m sphere: the old engine claimed an impact 0.53 and
#: 0.13 mm off the surface, with the marker moving outward, where the step's cubic interpolant dipped 4-7 um in
GRAZING = [
    ([-2262.076188806929, 1918.1647595938093, 1026.5598836481083], [1.1411662089560728, -0.10026628667391671,
                                                                     2.7019652823599642], 8000.0),
    ([2757.5548765107246, 1385.597993718236, 571.120622956069], [-1.2131536991666447, 1.5918786493481043,
                                                                  1.9953964733800023], 18_500.0),
]
SPHERE = dict(semi_axes=(3138.497951839685,) * 3, density=2880.6, rotation_period=70940.4)


@pytest.mark.parametrize("pos, vel, max_time", GRAZING)
def test_no_impact_where_the_exact_path_stays_outside(pos, vel, max_time):
    from tmgym.sim.reference import simulate_reference

    body = Ellipsoid(**SPHERE)
    r = simulate(body, pos, vel, 0.0, max_time=max_time, record_trajectory=True)
    ref = simulate_reference(body, pos, vel, 0.0, max_time=max_time)  # scipy DOP853 with a terminal event
    assert r.n_impacts == 0 and ref["impacts"] == [] and r.status == ref["status"] == "timeout"
    t, states = r.trajectory
    exact = np.isfinite(states[:, 3])  # the step ends (interior samples are the interpolant's)
    assert np.all(np.linalg.norm(states[exact, :3], axis=1) > SPHERE["semi_axes"][0])


def test_grazing_impacts_are_located_to_the_impact_tolerance():
    """Near-tangential releases from 0.1 um to 1 cm above the sphere, inward speeds down to 1e-12 m/s."""
    body = Ellipsoid(**SPHERE)
    radius = SPHERE["semi_axes"][0]
    rng = np.random.default_rng(5)
    n = 300
    p, nrm = body.surface_point(rng.uniform(-80, 80, n), rng.uniform(-180, 180, n))
    east = np.cross([0.0, 0.0, 1.0], nrm)
    east /= np.linalg.norm(east, axis=1, keepdims=True)
    north = np.cross(nrm, east)
    ang = rng.uniform(0, 2 * np.pi, n)[:, None]
    v_circular = np.sqrt(np.linalg.norm(body.acceleration(p), axis=1) * radius)
    vel = (rng.uniform(0.0, 1.0, n) * v_circular)[:, None] * (np.cos(ang) * east + np.sin(ang) * north)
    vel -= 10 ** rng.uniform(-12, -5, n)[:, None] * nrm
    pos = p + 10 ** rng.uniform(-7, -2, n)[:, None] * nrm
    r = simulate_batch(body, pos, vel, 0.0, max_time=20_000.0, max_recorded_impacts=1)
    hit = r.n_impacts > 0
    assert hit.sum() > 0.9 * n
    points = r.impacts[hit, 0, 1:4]
    v_in = r.impacts[hit, 0, 4:7]
    assert np.all(np.abs(np.linalg.norm(points, axis=1) - radius) < 1e-9)  # |p| - R: the exact distance
    assert np.all(np.einsum("ij,ij->i", v_in, points) < 0.0)  # every impact is a marker moving inward


# --- hangs ----------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def fast_castalia(shape_model):
    return Polyhedron.from_file(shape_model("castalia.obj"), unit="km", rotation_period=7200.0)


def test_coriolis_pressed_chatter_on_castalia_settles(fast_castalia):
    """Castalia at a 2 h period, e = 0.456: the marker skimmed a facet where the centrifugal force outweighs gravity
    (g_n < 0), pressed on by the Coriolis force alone; 1,499 impacts in 9.5 s and minutes of wall time before
    (issue #17). The settling rule now uses the full normal acceleration there."""
    body = fast_castalia
    e = 0.4561717020509975
    r = simulate(body, [628.369656868334, 199.9485867692138, -111.35819173103233],
                 [0.20206610696406796, -0.3099573200973947, -0.1341257391506935], restitution=e)
    assert r.status == "settled" and r.n_impacts < 50
    last = r.impacts[-1]
    n, v = last.normal, last.velocity_out
    g_n = -n @ body.effective_gravity(last.point)
    w = body.omega
    coriolis = np.array([2.0 * w * v[1], -2.0 * w * v[0], 0.0])
    a_n = g_n - n @ coriolis
    vn = n @ v
    assert g_n <= 0.0 < a_n and vn**2 / (2.0 * a_n) < 0.02
    assert r.settling_time == pytest.approx(last.time + 2.0 * vn / (a_n * (1.0 - e)), rel=1e-12)
    for imp in r.impacts[:-1]:  # no earlier rebound passed either form of the rule
        gn = -imp.normal @ body.effective_gravity(imp.point)
        vo = imp.velocity_out
        an = gn if gn > 0.0 else gn - imp.normal @ np.array([2.0 * w * vo[1], -2.0 * w * vo[0], 0.0])
        assert an <= 0.0 or (imp.normal @ vo) ** 2 / (2.0 * an) >= 0.02


def test_slide_into_a_crease_of_the_embedded_body_comes_to_rest():
    """Friction 0.37, e = 0.82: the slide jittered between two facets of a V-shaped crease for 1e6 steps (60 s)
    and was then reported settled (issue #17). The two facets hold the marker together: check that by statics."""
    body = embedded_irregular()
    mu = 0.3703420164858589
    r = simulate(body, [81.50987277697135, -295.011053815744, 179.52145514342726],
                 [-0.029993135431483672, 0.016056465520905464, -0.024856567508073156],
                 restitution=0.8212148883510192, friction=mu)
    assert r.status == "settled" and r.n_slide_steps < 10_000 and r.final_tangential_speed == 0.0
    assert r.settling_time <= 86_400.0
    p = r.final_position
    assert abs(body.surface_function(p)) < 1e-6
    # the facets meeting at the rest point
    normals = np.unique(np.round([imp.normal for imp in r.impacts[-6:]], 12), axis=0)
    assert len(normals) == 2
    n_a, n_b = normals
    a = body.effective_gravity(p)
    for n in (n_a, n_b):  # each alone would let it slide: |a_t| > mu N
        an = a @ n
        assert an < 0.0 and np.linalg.norm(a - an * n) > mu * -an
    # together they hold it: -a = N_a n_a + N_b n_b + f, N >= 0, f along the crease, |f| <= mu (N_a + N_b)
    edge = np.cross(n_a, n_b)
    edge /= np.linalg.norm(edge)
    a_edge = a @ edge
    rest = -(a - a_edge * edge)
    big_n = np.linalg.solve(np.array([[1.0, n_a @ n_b], [n_a @ n_b, 1.0]]), [rest @ n_a, rest @ n_b])
    assert np.all(big_n > 0.0) and abs(a_edge) <= mu * big_n.sum()
    np.testing.assert_allclose(big_n[0] * n_a + big_n[1] * n_b, rest, atol=1e-12 * np.linalg.norm(a))


# --- silent wrong answers: settled only when at rest by the rule, within max_time ------------------------------

def test_a_marker_creeping_under_a_net_pull_is_not_held_by_the_crease_rule():
    """CI's derandomized draw (stop 16): near the pole of a 2763 x 1839 x 23 m ellipsoid the slope's pull beats
    friction by 1.4e-9 m/s^2 (|a_t| 5.12e-8 > mu N 4.97e-8). Starting from rest the marker stayed below the rest
    speed for its first steps, each was counted as a restart "within 1 mm", and after 8 it was reported settled in a
    "crease" on a smooth ellipsoid after 7 s and 3.6e-8 m. It creeps on: nothing holds it."""
    body = Ellipsoid((2762.90566306266, 1839.397205857213, 22.61043838104798), density=500.0,
                     rotation_period=1137617.2500665656)
    mu = 0.005327466371031934
    r = simulate(body, [22.143944063077015, 0.0, 22.61563623450736], [0.0, 0.0, 0.0], restitution=0.994672533628968,
                 friction=mu, max_time=20_000.0)
    assert r.n_impacts == 1 and r.status == "timeout" and math.isnan(r.settling_time)
    assert r.final_tangential_speed > 0.0 and r.sliding_distance > 0.01
    # from (near) rest under a net pull that barely changes over its few centimetres: d = pull t^2 / 2
    a = body.effective_gravity(r.impacts[0].point)
    n = body.normal(r.impacts[0].point)
    pull = np.linalg.norm(a - (a @ n) * n) - mu * -(a @ n)
    assert pull > 0.0 and r.sliding_distance == pytest.approx(0.5 * pull * r.sliding_time**2, rel=0.05)


@pytest.mark.parametrize("rotation_period, pos, vel, kw", [
    # release 11 of the stress run (seed 0): friction 2e-5 in a crease whose pull along the crease line (2.05e-5
    # m/s^2) beats what friction can hold (4.6e-9): it was reported at rest there by the crease rule
    (68400.0, [75.46287588699508, 83.38384242885732, 122.09387810803084],
     [4.741156436973085e-05, -0.00015058069869254928, 0.00010620983405675857],
     dict(restitution=0.06417012931378063, friction=2.0851469450492485e-05, scale_height=15.393261268750676)),
    # release 843: a slide that lifts off, flies on and times out (the check took the first trapping impact for
    # the last one)
    (11127.497134347632, [-163.53976978951124, -142.09346511605835, 163.3185695214744],
     [0.48021705938823767, -0.3395130488550524, -0.2821200874389478],
     dict(restitution=0.0, friction=0.006715735026424331, scale_height=2.4579482508173687,
          max_time=1086.2492395094912)),
])
def test_stress_releases_on_the_shipped_field_keep_every_rule(shipped_embedded_field, rotation_period, pos, vel, kw):
    """Two releases of ``scripts/stress_sim.py --kinds embedded --n 2000 --seed 0`` (docs/benchmarks.md, Stress),
    checked against every rule of tests/sim/release_fuzz.py (a settled marker at rest by statics of the facets it
    touches, the settling rule at the right impact)."""
    import release_fuzz as fz

    body = embedded_irregular(rotation_period=rotation_period, field="grid")
    assert len(body.kernel_model().poly.grid_h) > 0  # the shipped field, from the cache the fixture filled
    opts = fz.Options(kw["restitution"], friction=kw["friction"], scale_height=kw["scale_height"],
                      max_time=kw.get("max_time", 86_400.0))
    r = simulate(body, pos, vel, max_recorded_impacts=4096, **kw)
    assert fz.violations(body, fz.surface_oracle(body), opts, r) == []


def test_a_coriolis_held_rest_on_castalia_keeps_every_rule(shape_model):
    """Castalia release 15 of the stress run (seed 0, 2 h spin, e = 0): where g_n = -2.5e-5 m/s^2 only the Coriolis
    force of the rebound holds the marker on, and the settling rule uses it (documented); the check applies the
    same rule (it used g_n alone and called the apex infinite). The direct field: no grid to build."""
    import release_fuzz as fz

    body = Polyhedron.from_file(shape_model("castalia.obj"), unit="km", density=2100.0, rotation_period=7200.0)
    pos = [278.3491173438839, -387.9912783346579, -136.02607827482262]
    vel = [-0.14862620633963883, 0.13449787254762952, -0.042139457333026424]
    opts = fz.Options(0.0, scale_height=0.4151793464404841)
    r = simulate(body, pos, vel, restitution=0.0, scale_height=opts.scale_height, max_recorded_impacts=4096)
    imp = r.impacts[0]
    assert r.status == "settled" and r.n_impacts == 1
    assert -imp.normal @ body.effective_gravity(imp.point) < 0.0  # the centrifugal force wins along n
    assert fz.violations(body, fz.surface_oracle(body), opts, r) == []


@pytest.mark.parametrize("axes, density, period, pos, vel, kw", [
    # release 3161 of the 100,000 ellipsoid stress run: 2,000 impacts, the default max_impacts, end it "budget"
    ((3413.435125663256, 273.9644438529476, 161.9049911863997), 6859.2558965147955, 30139.8700461642,
     [-15.773707718753563, -66.4965772642421, 157.19972692659772],
     [0.00027153107138621165, -0.0005389515035862416, -7.960450436809158e-05],
     dict(restitution=0.9993773444272815, scale_height=0.01015683565360736)),
    # release 82719: an impact 9.9996e-10 m from the surface (exact closest point), which the check's first-order
    # distance put at 1.00001e-9 m, beyond the 1e-9 m tolerance by less than the coordinates' rounding at 1.4 km
    ((2952.1932841364805, 372.0875971822004, 125.14485797537955), 4701.420147312119, 796620.6601310179,
     [1448.9566433496616, -324.2135734234332, -4.3093799763107326],
     [0.00010414548135725631, -0.0008625792522219058, 0.004762013111704935],
     dict(restitution=0.9966939773791784, scale_height=0.0020007711127153836, max_time=117315.03441207137)),
])
def test_stress_releases_on_ellipsoids_keep_every_rule(axes, density, period, pos, vel, kw):
    """Two releases of ``scripts/stress_sim.py --kinds ellipsoid --n 100000 --seed 0`` against every rule of
    tests/sim/release_fuzz.py (budgets at simulate's defaults, impact points within the tolerance)."""
    import release_fuzz as fz

    body = Ellipsoid(axes, density=density, rotation_period=period)
    opts = fz.Options(kw["restitution"], scale_height=kw["scale_height"], max_time=kw.get("max_time", 86_400.0))
    r = simulate(body, pos, vel, max_recorded_impacts=4096, **kw)
    assert fz.violations(body, fz.surface_oracle(body), opts, r) == []


def _fast_prolate(spin_over_tip_breakup: float) -> Ellipsoid:
    """A 300 x 100 x 100 m ellipsoid spun that many times faster than the rate at which its long end's
    centrifugal force equals gravity there (so the ends fling a marker off, the waist holds it)."""
    slow = Ellipsoid((300.0, 100.0, 100.0), density=2000.0, rotation_period=1e6)
    tip_rate = math.sqrt(-slow.acceleration(np.array([300.0, 0.0, 0.0]))[0] / 300.0)
    return Ellipsoid((300.0, 100.0, 100.0), density=2000.0, rotation_period=2.0 * math.pi / (tip_rate * spin_over_tip_breakup))


@pytest.mark.parametrize("spin, lon", [(1.02, 5.0), (1.1, 10.0)])
def test_a_slide_onto_ground_that_pulls_the_marker_off_lifts_off(spin, lon):
    """Friction 0.05, e = 0.3, dropped from 1 m near a fast prolate body's long end: the slide ran to where the
    effective gravity points off the surface (a_n = +1.1e-7 and +7.9e-7 m/s^2) and was reported settled there.
    Nothing holds a marker there: the slide lifts off and the flight goes on to another ending; where a later
    slide does come to rest, the surface presses on it and friction holds it (statics of the rest point)."""
    body = _fast_prolate(spin)
    p, n = body.surface_point(0.0, lon)
    mu = 0.05
    r = simulate(body, p + n, np.zeros(3), restitution=0.3, friction=mu, max_recorded_impacts=4096)
    assert r.sliding_distance > 10.0 and r.n_impacts >= 2  # it landed, hopped and slid before lifting off
    if r.status == "settled":
        q = r.final_position
        m = body.normal(q)
        a = body.effective_gravity(q)
        an = a @ m
        assert an < 0.0 and np.linalg.norm(a - an * m) <= mu * -an * (1.0 + 1e-9)
        assert r.final_tangential_speed == 0.0
    else:  # (both releases here are flung off for good)
        assert r.status == "escaped" and math.isnan(r.settling_time)
        assert np.linalg.norm(r.final_position) > 10.0 * 300.0



def test_slide_still_moving_at_max_time_is_a_timeout(nominal):
    """friction 1e-6 at (0, 45): a 5.98 km slide over 86,400 s with 0.091 m/s left was reported settled."""
    p, n = nominal.surface_point(0.0, 45.0)
    east = np.cross([0.0, 0.0, 1.0], n)
    east /= np.linalg.norm(east)
    r = simulate(nominal, p + 100 * n, -0.1 * n + 0.05 * east, friction=1e-6)
    assert r.status == "timeout" and math.isnan(r.settling_time)
    assert r.final_time == pytest.approx(86_400.0, abs=1e-9) and r.final_tangential_speed > 0.05
    assert r.sliding_time == pytest.approx(86_400.0 - r.impacts[-1].time, rel=1e-3)
    assert abs(nominal.surface_function(r.final_position)) < 1e-6
    cut = simulate(nominal, p + 100 * n, -0.1 * n + 0.05 * east, friction=1e-6, max_slide_steps=1000)
    assert cut.status == "budget" and cut.n_slide_steps == 1000 and math.isnan(cut.settling_time)
    assert cut.final_time < 86_400.0


def test_tail_of_hops_past_max_time_is_a_timeout(nominal):
    """e = 0.9, scale height 100 m: settled at 17,866 s although max_time was 1,000 s (issue #17)."""
    p, n = nominal.surface_point(0.0, 45.0)
    args = (nominal, p + 100 * n, -0.1 * n)
    kw = dict(restitution=0.9, scale_height=100.0)
    free = simulate(*args, **kw)
    assert free.status == "settled" and free.n_impacts == 1
    imp = free.impacts[0]
    vn = imp.normal @ imp.velocity_out
    gn = -imp.normal @ nominal.effective_gravity(imp.point)
    assert free.settling_time == pytest.approx(imp.time + 2.0 * vn / (gn * 0.1), rel=1e-12)
    assert free.settling_time > 17_000.0
    cut = simulate(*args, max_time=1000.0, **kw)
    assert cut.status == "timeout" and math.isnan(cut.settling_time)
    assert cut.final_time == imp.time < 1000.0
    np.testing.assert_array_equal(cut.final_position, imp.point)
    np.testing.assert_array_equal(cut.final_velocity, imp.velocity_out)


def test_budgets_end_a_trajectory_with_their_own_status(nominal):
    pos, _ = nominal.surface_point(0.0, 45.0)
    pos = pos * 1.2
    # dropped from rest it can never escape, and with e = 0.99 and a tiny scale height it bounces on and on
    r = simulate(nominal, pos, np.zeros(3), 0.99, scale_height=1e-12, max_impacts=25)
    assert r.status == "budget" and r.n_impacts == 25 and math.isnan(r.settling_time)
    np.testing.assert_array_equal(r.final_position, r.impacts[-1].point)
    r = simulate(nominal, pos, np.zeros(3), 0.99, scale_height=1e-12, max_steps=300)
    assert r.status == "budget" and r.n_steps == 300
    r = simulate(nominal, pos, np.zeros(3), 0.99, scale_height=1e-12, max_time=3000.0)
    assert r.status == "timeout" and r.final_time == pytest.approx(3000.0)
    batch = simulate_batch(nominal, np.stack([pos, pos]), np.zeros((2, 3)), 0.99, scale_height=1e-12,
                           max_impacts=25, max_recorded_impacts=0)
    assert list(batch.status) == ["budget", "budget"] and batch.impacts.shape == (2, 0, 13)
    np.testing.assert_array_equal(batch.n_impacts, [25, 25])  # counted, though none is recorded
    assert np.all(np.isfinite(batch.first_impact))


def test_budget_is_scored_like_a_timeout():
    from tmgym.envs.config import RewardConfig
    from tmgym.envs.reward import BUDGET, INVALID, STATUS_NAMES, TIMEOUT, reward
    from tmgym.sim.engine import STATUS_NAMES as SIM_NAMES

    assert tuple(STATUS_NAMES[: len(SIM_NAMES)]) == SIM_NAMES and STATUS_NAMES[INVALID] == "invalid"
    cfg = RewardConfig(timeout_penalty=7.0, escape_penalty=3.0, invalid_penalty=5.0)
    rew, _, _ = reward(np.array([TIMEOUT, BUDGET, INVALID]), np.full(3, np.nan), np.full(3, np.nan), cfg)
    np.testing.assert_array_equal(rew, [-7.0, -7.0, -5.0])


# --- bad input: ValueError naming the parameter, before any compiled code runs --------------------------------

@pytest.fixture
def no_engine(monkeypatch):
    """Fail the test if the compiled engine is reached."""
    import importlib

    sim = importlib.import_module("tmgym.sim.simulate")  # the module (tmgym.sim.simulate is also the function)

    def boom(*args, **kwargs):
        raise AssertionError("the compiled engine ran on bad input")

    monkeypatch.setattr(sim, "run_range", boom)
    monkeypatch.setattr(sim, "first_inside", boom)
    monkeypatch.setattr(Ellipsoid, "kernel_model", boom)


@pytest.mark.parametrize("kwargs, name", [
    (dict(max_steps=0.5), "max_steps"),
    (dict(max_steps=1e30), "max_steps"),
    (dict(max_steps=0), "max_steps"),
    (dict(max_steps=True), "max_steps"),
    (dict(max_impacts=2.5), "max_impacts"),
    (dict(max_impacts=0), "max_impacts"),
    (dict(max_slide_steps=-1), "max_slide_steps"),
    (dict(max_slide_steps="10"), "max_slide_steps"),
    (dict(max_recorded_impacts=0.5), "max_recorded_impacts"),
    (dict(max_recorded_impacts=1e12), "max_recorded_impacts"),
    (dict(max_recorded_impacts=-1), "max_recorded_impacts"),
    (dict(record_trajectory=True, max_trajectory_points=1.5), "max_trajectory_points"),
    (dict(record_trajectory="yes"), "record_trajectory"),
    (dict(n_threads=0), "n_threads"),
    (dict(n_threads=-1), "n_threads"),
    (dict(n_threads=1.5), "n_threads"),
    (dict(n_threads="2"), "n_threads"),
    (dict(scale_height=None), "scale_height"),
    (dict(max_time="1000"), "max_time"),
    (dict(rtol=None), "rtol"),
    (dict(rtol=1e-300), "rtol"),
    (dict(atol="x"), "atol"),
    (dict(max_step=1j), "max_step"),
    (dict(escape_radius="far"), "escape_radius"),
    (dict(impact_tolerance=None), "impact_tolerance"),
    (dict(friction=True), "friction"),
    (dict(friction=1 + 0j), "friction"),
    (dict(friction=np.array([True, False])), "friction"),
    (dict(restitution=True), "restitution"),
    (dict(restitution=None), "restitution"),
    (dict(restitution=["0.1", "0.2"]), "restitution"),
    (dict(positions=[[1e154, 0.0, 0.0], [0.0, 0.0, 400.0]]), "positions"),
    (dict(positions=[[800.0, 0.0, 0.0], [0.0, 0.0, 400.0j]]), "positions"),
    (dict(positions=[[800.0, 0.0, 0.0], [True, 0.0, 400.0]]), "positions"),
    (dict(velocities=[[0.0, 0.0, 0.0], [3e8, 0.0, 0.0]]), "velocities"),
    (dict(velocities=[["0", "0", "0"], [0.0, 0.0, 0.0]]), "velocities"),
    (dict(body="nominal"), "body"),
])
def test_bad_batch_input_names_the_parameter(nominal, no_engine, kwargs, name):
    args = dict(body=nominal, positions=[[800.0, 0.0, 0.0], [0.0, 0.0, 400.0]], velocities=np.zeros((2, 3)),
                restitution=0.1)
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        simulate_batch(args.pop("body"), args.pop("positions"), args.pop("velocities"), **args)


@pytest.mark.parametrize("kwargs, name", [
    (dict(position=[1e154, 0.0, 0.0]), "positions"),
    (dict(position=[800.0, 0.0, None]), "position"),
    (dict(velocity=[0.0, 0.0, 1j]), "velocity"),
    (dict(restitution=True), "restitution"),
    (dict(friction=np.array([0.1])), "friction"),
    (dict(max_steps=0.5), "max_steps"),
    (dict(max_recorded_impacts=0.5), "max_recorded_impacts"),
])
def test_bad_single_input_names_the_parameter(nominal, no_engine, kwargs, name):
    args = dict(position=[800.0, 0.0, 0.0], velocity=np.zeros(3), restitution=0.1)
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        simulate(nominal, args.pop("position"), args.pop("velocity"), **args)


def test_integral_floats_and_numpy_numbers_are_accepted(nominal):
    pos, n = nominal.surface_point(10.0, 20.0)
    ref = simulate(nominal, pos + 50 * n, -0.05 * n, 0.3)
    same = simulate(nominal, list(pos + 50 * n), -0.05 * n, np.float64(0.3), max_steps=2e5,
                    max_impacts=np.int64(2000), max_recorded_impacts=1024.0, scale_height=np.float64(0.02))
    assert same.settling_time == ref.settling_time
    batch = simulate_batch(nominal, [pos + 50 * n], [-0.05 * n], [0.3], n_threads=np.int32(2))
    assert batch.settling_time[0] == ref.settling_time
