"""Property-based tests of the simulator (issue #17): random bodies, releases and options, documented rules.

Hypothesis draws ellipsoids (semi-axes 10 m - 5 km, 500-8000 kg/m^3, spin from 1000 h to 0.95 of breakup),
the embedded contact binary with a precomputed field (three densities and spins) and, with
TMGYM_PROPERTIES_CASTALIA=1, Castalia; releases above the surface at any latitude, longitude and altitude
(1 mm to two body radii) at rest, level (grazing), into the surface or in any direction, up to three times the
circular speed; restitution in [0, 1) (up to 1 - 1e-6), friction 0-1 (down to 1e-6), scale heights of
1 mm - 100 m, time limits of 10 s - 2e5 s. Every release must keep every rule of
:func:`release_fuzz.violations` (the documented statuses, finite fields, times within max_time, impact points
on the surface, eq. (4) with its Coulomb impulse, the settling rule), and a batch must equal its single runs
bit for bit. Each release's work is capped (``max_steps`` and, where the engine has them, ``max_impacts`` and
``max_slide_steps``) so that no draw can hang the suite.

Settings: profile "tmgym-properties" (no deadline, TMGYM_PROPERTY_EXAMPLES examples per test, default 30;
derandomized and without an example database when CI is set, so CI runs are reproducible; elsewhere failing
examples are kept in Hypothesis's .hypothesis/ folder, which ignores itself in git; no shrinking unless
TMGYM_PROPERTY_SHRINK is set). A failure prints the release as one line of Python (``simulate(...)``)
that repeats it.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, example, given, note, settings
from hypothesis import strategies as st

import release_fuzz as fz
from tmgym.bodies import Ellipsoid
from tmgym.constants import SECONDS_PER_HOUR
from tmgym.sim import simulate, simulate_batch

CI = bool(os.environ.get("CI"))
settings.register_profile(
    "tmgym-properties",
    deadline=None,
    max_examples=int(os.environ.get("TMGYM_PROPERTY_EXAMPLES", "30")),
    derandomize=CI,
    **({"database": None} if CI else {}),  # elsewhere failing examples are replayed first on the next run
    suppress_health_check=[HealthCheck.too_slow],  # a draw builds a body and runs a release: slow by design
    # Shrinking reruns a failing release hundreds of times (up to Hypothesis's 5-minute limit); a failure's note
    # already gives the full release, so shrink only on request.
    phases=[Phase.explicit, Phase.reuse, Phase.generate, Phase.target]
    + ([Phase.shrink, Phase.explain] if os.environ.get("TMGYM_PROPERTY_SHRINK") else []),
    print_blob=True,
)
PROFILE = settings.get_profile("tmgym-properties")

#: work caps per release, so that a marker that chatters or slides for ever ends in bounded time (an engine without
#: max_slide_steps still slides up to its fixed 1e6 steps: ~0.4 s on an ellipsoid, ~4 s on the embedded body)
ELLIPSOID_CAPS = fz.budget_keywords(max_steps=3000, max_impacts=1000, max_slide_steps=50_000)
POLYHEDRON_CAPS = fz.budget_keywords(max_steps=600, max_impacts=300, max_slide_steps=20_000)
#: the embedded body at subdivision 2 (320 faces) with a coarse two-level field: built in seconds, cached on disk
EMBEDDED_GRID = (("far_margin", 0.5), ("max_height", 200.0), ("near_radius", 70.0), ("spacing", 26.5),
                 ("verify_points", 1500))
#: (density kg/m^3, spin: None = 19 h, 0 = SLOWEST_PERIOD, 1 = 0.95 of breakup) of the embedded bodies drawn
EMBEDDED_VARIANTS = ((3000.0, None), (500.0, 0.0), (8000.0, 1.0))


def log_uniform(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(math.log(lo), math.log(hi)).map(math.exp)


def options(caps: dict[str, int]) -> st.SearchStrategy[fz.Options]:
    """Restitution, friction, scale height and time limit; every impact is recorded (max_steps bounds them)."""
    return st.builds(
        fz.Options,
        restitution=st.one_of(st.just(0.0), st.floats(0.0, 1.0, exclude_max=True),
                              log_uniform(1e-6, 0.5).map(lambda x: 1.0 - x)),
        friction=st.one_of(st.just(0.0), st.floats(0.0, 1.0), log_uniform(1e-6, 1e-2)),
        scale_height=st.one_of(st.just(0.02), log_uniform(1e-3, 100.0)),
        max_time=st.one_of(st.just(86_400.0), log_uniform(10.0, 2e5)),
        caps=st.just(tuple(sorted(caps.items()))),
        record=st.just(caps["max_steps"]),
    )


@st.composite
def releases(draw, body) -> fz.Release:
    lat = draw(st.floats(-90.0, 90.0))
    lon = draw(st.floats(-180.0, 180.0))
    altitude = draw(log_uniform(1e-3, 2.0 * body.bounding_radius))
    mode = draw(st.sampled_from(["down", "grazing", "any", "rest"]))
    speed = draw(log_uniform(1e-4, 3.0)) * fz.circular_speed(body, lat, lon)
    v = fz.velocity_enu(mode, speed, draw(st.floats(0.0, 360.0)), draw(st.floats(-90.0, 90.0)))
    return fz.Release(lat, lon, altitude, v)


@st.composite
def ellipsoid_cases(draw):
    axes = [draw(log_uniform(10.0, 5000.0)) for _ in range(3)]
    spec = fz.ellipsoid_spec(axes, draw(st.floats(500.0, 8000.0)), draw(st.floats(0.0, 1.0)), max_fraction=0.95)
    return spec, draw(releases(spec.build())), draw(options(ELLIPSOID_CAPS))


def embedded_spec(density: float, spin_u: float | None) -> fz.BodySpec:
    period = 19.0 * SECONDS_PER_HOUR
    if spin_u is not None:
        at_rest = fz.BodySpec("embedded", density, None, subdivisions=2, grid=None).build()
        period = fz.spin_period(spin_u, fz.breakup_spin_rate(at_rest), 0.95)
    return fz.BodySpec("embedded", density, period, subdivisions=2, grid=EMBEDDED_GRID)


@st.composite
def embedded_cases(draw):
    spec = embedded_spec(*draw(st.sampled_from(EMBEDDED_VARIANTS)))
    return spec, draw(releases(spec.build())), draw(options(POLYHEDRON_CAPS))


@st.composite
def castalia_cases(draw):
    spec = fz.BodySpec("castalia", 2100.0, draw(st.sampled_from([4.07 * SECONDS_PER_HOUR, 7200.0])))
    return spec, draw(releases(spec.build())), draw(options(POLYHEDRON_CAPS))


def check(case) -> None:
    """Run one drawn release and assert every rule (the failure message is the list of broken rules)."""
    spec, release, opts = case
    body = spec.build()
    pos, vel = release.state(body)
    assume(body.surface_function(pos) > 0.0)  # a normal over a concavity can point into the body
    note(fz.reproducer(spec, pos, vel, opts))
    r = fz.run_release(body, pos, vel, opts)
    note(f"-> {r.status}, {r.n_impacts} impacts, {r.n_steps} steps, t={r.final_time!r}, "
         f"settling_time={r.settling_time!r}, slide {r.sliding_time!r} s")
    bad = fz.violations(body, fz.surface_oracle(body), opts, r)
    assert not bad, "\n".join(bad)


NOMINAL = fz.BodySpec("ellipsoid", 3000.0, 19.0 * SECONDS_PER_HOUR, semi_axes=Ellipsoid.nominal().semi_axes)
_E_CAPS = tuple(sorted(ELLIPSOID_CAPS.items()))
_E_RECORD = ELLIPSOID_CAPS["max_steps"]


@PROFILE
@given(case=ellipsoid_cases())
# issue #17's reproducers on ellipsoids: the crash just below a flattened ellipsoid's surface, the friction slide
# cut and reported settled, the settling tail added past max_time
@example(case=(fz.BodySpec("ellipsoid", 3000.0, None, semi_axes=(1000.0, 100.0, 10.0)),
               fz.Release(0.0, 0.0, 160.0, (0.0, 0.0, -0.01)), fz.Options(0.1, caps=_E_CAPS, record=_E_RECORD)))
@example(case=(NOMINAL, fz.Release(0.0, 45.0, 100.0, (0.05, 0.0, -0.1)),
               fz.Options(0.1, friction=1e-6, caps=_E_CAPS, record=_E_RECORD)))
@example(case=(NOMINAL, fz.Release(0.0, 45.0, 100.0, (0.0, 0.0, -0.1)),
               fz.Options(0.9, scale_height=100.0, max_time=1000.0, caps=_E_CAPS, record=_E_RECORD)))
def test_ellipsoid_releases_keep_the_documented_rules(case):
    check(case)


@PROFILE
@given(case=embedded_cases())
# CI's derandomized draw of stop 15: a slide that ends at rest in a concave crease (facets 178/179 of the
# subdivision-2 body), where neither facet alone holds the marker but both together do
@example(case=(embedded_spec(8000.0, 1.0),
               fz.Release(9.359660585904442e-245, -89.69912630452461, 1.0,
                          (0.003159362214349268, 0.1810015504208665, -0.039784482925706764)),
               fz.Options(0.7768698398515702, friction=0.07420709732425813, caps=tuple(sorted(POLYHEDRON_CAPS.items())),
                          record=POLYHEDRON_CAPS["max_steps"])))
def test_embedded_body_releases_keep_the_documented_rules(case):
    check(case)


@pytest.mark.skipif(not os.environ.get("TMGYM_PROPERTIES_CASTALIA"),
                    reason="opt-in (TMGYM_PROPERTIES_CASTALIA=1): builds Castalia's default field once (minutes)")
@PROFILE
@given(case=castalia_cases())
def test_castalia_releases_keep_the_documented_rules(case):
    check(case)  # a missing shape file is a FileNotFoundError naming it


def _fields(r) -> list:
    """Every output of one release, as bytes where numeric (so -0.0 and NaN payloads count too)."""
    nums = [r.settling_time, r.n_impacts, r.first_impact, r.first_impact_time, r.final_position, r.final_velocity,
            r.final_tangential_speed, r.final_time, r.sliding_time, r.sliding_distance, r.n_steps, r.impact_table]
    return [r.status] + [np.asarray(x).tobytes() for x in nums]


@st.composite
def batches(draw):
    """A body (an ellipsoid, or the embedded body) and 2-5 releases with their own restitution and friction.

    Time limits stay at 10-1000 s: the check is bit-for-bit agreement, which long slides do not test better.
    """
    if draw(st.booleans()):
        spec, _, _ = draw(ellipsoid_cases())
        caps = ELLIPSOID_CAPS
    else:
        spec, _, _ = draw(embedded_cases())
        caps = POLYHEDRON_CAPS
    body = spec.build()
    n = draw(st.integers(2, 5))
    states = [draw(releases(body)).state(body) for _ in range(n)]
    assume(all(body.surface_function(p) > 0.0 for p, _ in states))
    e = [draw(st.floats(0.0, 0.99)) for _ in range(n)]
    mu = [draw(st.one_of(st.just(0.0), st.floats(0.0, 1.0))) for _ in range(n)]
    opts = fz.Options(0.0, scale_height=draw(log_uniform(1e-3, 10.0)), max_time=draw(log_uniform(10.0, 1000.0)),
                      caps=tuple(sorted(caps.items())), record=caps["max_steps"])
    return spec, body, np.array([p for p, _ in states]), np.array([v for _, v in states]), e, mu, opts


@PROFILE
@given(batch=batches())
def test_a_batch_equals_its_single_runs_bit_for_bit(batch):
    spec, body, pos, vel, e, mu, opts = batch
    kw = opts.keywords()
    kw.pop("friction")
    note(f"{spec.code()}: positions {pos.tolist()}, velocities {vel.tolist()}, e {e}, mu {mu}, {kw}")
    out = simulate_batch(body, pos, vel, np.array(e), friction=np.array(mu), **kw)
    for i in range(len(pos)):
        single = simulate(body, pos[i], vel[i], e[i], friction=mu[i], **kw)
        assert _fields(out[i]) == _fields(single), f"release {i} differs between the batch and its single run"


def test_static_friction_load_of_a_facet_a_crease_and_a_pit():
    """The oracle's rest rule against hand-solved contacts: the plain facet rule, a symmetric V crease (the
    normals carry all but the load along the crease line) and a pit of three facets (no friction needed)."""
    a = np.array([0.3, 0.0, -1.0])  # m/s^2, tilted 16.7 deg off the facet normal z
    load, hold, k = fz.static_friction_load(a, np.array([[0.0, 0.0, 1.0]]), 0.5)
    assert (k, load, hold) == (1, pytest.approx(0.3, rel=1e-12), pytest.approx(0.5, rel=1e-12))
    s = math.sqrt(0.5)
    crease = np.array([[s, 0.0, s], [-s, 0.0, s]])  # a V along y: a_x and a_z are carried, a_y is not
    load, hold, k = fz.static_friction_load(np.array([0.3, 0.2, -1.0]), crease, 0.1)
    # -a = l1 n1 + l2 n2 + f e_y: l1 + l2 = sqrt(2) * 1.0, l1 - l2 = -sqrt(2) * 0.3
    assert (k, load, hold) == (2, pytest.approx(0.2, rel=1e-12), pytest.approx(0.1 * math.sqrt(2.0), rel=1e-12))
    pit = np.array([[s, 0.0, s], [-0.5 * s, 0.75**0.5 * s, s], [-0.5 * s, -(0.75**0.5) * s, s]])
    load, hold, k = fz.static_friction_load(np.array([0.1, -0.1, -1.0]), pit, 0.0)
    assert k == 3 and load == pytest.approx(0.0, abs=1e-12)
    load, _, k = fz.static_friction_load(np.array([0.0, 0.0, 1.0]), crease, 0.5)  # pulled off the surface
    assert (k, load) == (0, pytest.approx(1.0, rel=1e-12))
