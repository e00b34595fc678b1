"""Random bodies, releases and options for the simulator, and the rules every release must satisfy.

Shared by tests/sim/test_properties.py (Hypothesis draws the numbers) and scripts/stress_sim.py (numpy draws
them, 100,000 at a time), so that the two agree on what a release is and on what counts as a violation.
:func:`violations` returns plain-text findings (an empty list is a pass) rather than asserting, so that a
stress run can count them. Everything it checks is computed here with numpy and trimesh, not with the
engine's kernels (only the body's configured gravity is taken from the body).

The rules are the documented ones (README "Settling time" and "Other endings", tmgym.sim.engine):

- status is one of the documented names (``budget``, a spent per-trajectory budget, only where the engine's
  STATUS_NAMES has it; there "timeout" means that the simulated time reached max_time);
- settling_time is finite iff settled, first impact (point and time) finite iff n_impacts > 0, the final
  position, velocity and time always finite; no time beyond max_time;
- a release settles at the first impact whose rebound apex (n.v')^2 / (2 g_n) is below the scale height,
  g_n the effective gravity along -n there, and not before; its settling time is that impact's time plus
  2 n.v' / (g_n (1 - e)) plus the slide's time; without friction the rest point is that impact's point,
  with friction the slide ends at rest (tangential speed 0) on the surface where static friction holds,
  |a_t| <= mu N;
- every impact point lies within impact_tolerance of the surface and follows eq. (4) with the Coulomb
  impulse: n.v_out = -e n.v_in, |v_t,out| = max(|v_t,in| - mu (1 + e) |n.v_in|, 0), so |v_out| <= |v_in|;
- no state ends inside the body; an escape is beyond escape_radius with positive two-body energy.
"""

from __future__ import annotations

import functools
import inspect
import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import trimesh

from tmgym.bodies import Ellipsoid, Polyhedron, embedded_irregular
from tmgym.bodies.base import Body, local_frame
from tmgym.constants import SECONDS_PER_HOUR
from tmgym.sim import simulate
from tmgym.paths import shapes_dir
from tmgym.sim.engine import STATUS_NAMES

#: keywords of :func:`tmgym.sim.simulate` this engine has (the per-trajectory budgets of issue #17 are new)
SIMULATE_KEYWORDS = frozenset(inspect.signature(simulate).parameters)
#: simulate's defaults: the budgets a release without explicit caps runs under
SIMULATE_DEFAULTS = {k: p.default for k, p in inspect.signature(simulate).parameters.items()
                     if p.default is not inspect.Parameter.empty}
HAS_BUDGET_STATUS = "budget" in STATUS_NAMES
DOCUMENTED_STATUSES = frozenset({"settled", "escaped", "timeout"} | ({"budget"} if HAS_BUDGET_STATUS else set()))

#: relative slack for comparing the engine's floating-point sums with the same formula evaluated here
REL = 1e-9
#: m: facets this close to a rest point carry the marker (the engine's crease rule holds it within 1 mm)
CONTACT_RADIUS = 1e-3
#: the slowest spin drawn (s)
SLOWEST_PERIOD = 1000.0 * SECONDS_PER_HOUR
#: the real shape model (see tmgym.paths.shapes_dir; this module is also imported by scripts/stress_sim.py)
CASTALIA = shapes_dir() / "castalia.obj"


def budget_keywords(max_steps: int, max_impacts: int, max_slide_steps: int) -> dict[str, int]:
    """The per-trajectory work caps this engine accepts (``max_impacts`` and ``max_slide_steps`` only where present)."""
    caps = {"max_steps": max_steps, "max_impacts": max_impacts, "max_slide_steps": max_slide_steps}
    return {k: v for k, v in caps.items() if k in SIMULATE_KEYWORDS}


# --- bodies ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BodySpec:
    """A body to build: an ellipsoid, the embedded contact binary, or Castalia (``kind``), SI units.

    ``grid`` holds :class:`~tmgym.bodies.FieldGridSpec` options as sorted (name, value) pairs (``()`` is the
    default grid, ``None`` the direct field) so that a spec is hashable and built bodies can be cached.
    """

    kind: str
    density: float
    rotation_period: float | None
    semi_axes: tuple[float, float, float] | None = None
    subdivisions: int = 3
    grid: tuple[tuple[str, float], ...] | None = ()

    def build(self) -> Body:
        if self.kind == "ellipsoid":
            return Ellipsoid(self.semi_axes, density=self.density, rotation_period=self.rotation_period)
        return _build_polyhedron(self)

    def code(self) -> str:
        """A Python expression that builds this body."""
        if self.kind == "ellipsoid":
            return f"Ellipsoid({self.semi_axes!r}, density={self.density!r}, rotation_period={self.rotation_period!r})"
        field_kw = "" if self.grid is None else f", field='grid', grid={dict(self.grid)!r}"
        if self.kind == "embedded":
            return (f"embedded_irregular(density={self.density!r}, rotation_period={self.rotation_period!r}, "
                    f"subdivisions={self.subdivisions}{field_kw})")
        return (f"Polyhedron.from_file({str(CASTALIA)!r}, unit='km', density={self.density!r}, "
                f"rotation_period={self.rotation_period!r}{field_kw})")


@functools.lru_cache(maxsize=4)
def _build_polyhedron(spec: BodySpec) -> Polyhedron:
    """Polyhedra are built once per spec (a precomputed field is read from disk, or built, each time otherwise)."""
    kw = {} if spec.grid is None else dict(field="grid", grid=dict(spec.grid))
    if spec.kind == "embedded":
        return embedded_irregular(density=spec.density, rotation_period=spec.rotation_period,
                                  subdivisions=spec.subdivisions, **kw)
    if spec.kind == "castalia":
        return Polyhedron.from_file(CASTALIA, unit="km", density=spec.density, rotation_period=spec.rotation_period,
                                    **kw)
    raise ValueError(f"kind must be 'ellipsoid', 'embedded' or 'castalia', got {spec.kind!r}")


def breakup_spin_rate(body: Body) -> float:
    """Spin rate (rad/s) at which the centrifugal pull first matches gravity's pull towards the axis, over the
    surface points farthest from the spin axis (the long axis's tips of an ellipsoid, a polyhedron's vertices)."""
    if isinstance(body, Ellipsoid):
        pts = np.array([[body.semi_axes[0], 0.0, 0.0]])
    else:
        v = body.vertices
        rho = np.hypot(v[:, 0], v[:, 1])
        pts = v[rho > 0.5 * rho.max()]
    rho = np.hypot(pts[:, 0], pts[:, 1])
    g = body.acceleration(pts)
    inward = -(g[:, 0] * pts[:, 0] + g[:, 1] * pts[:, 1]) / rho
    return float(np.sqrt(np.min(inward / rho)))


def spin_period(u: float, breakup_rate: float, max_fraction: float) -> float:
    """Period (s) log-uniformly placed by u in [0, 1] between SLOWEST_PERIOD (u=0) and max_fraction of breakup."""
    slow = 2.0 * math.pi / SLOWEST_PERIOD
    fast = max_fraction * breakup_rate
    return 2.0 * math.pi / (slow * (fast / slow) ** u)


def ellipsoid_spec(axes, density: float, spin_u: float, max_fraction: float) -> BodySpec:
    """An ellipsoid of these semi-axes (any order, m) and density, spun by ``spin_period(spin_u, ...)``."""
    a, b, c = sorted((float(x) for x in axes), reverse=True)
    at_rest = Ellipsoid((a, b, c), density=density, rotation_period=None)
    period = spin_period(spin_u, breakup_spin_rate(at_rest), max_fraction)
    return BodySpec("ellipsoid", float(density), period, semi_axes=(a, b, c))


# --- releases and options -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Release:
    """A release above the surface point at planetocentric (lat, lon) (deg), ``altitude`` (m) along its normal,
    with velocity (east, north, up) in that point's local frame (m/s, relative to the rotating surface)."""

    lat: float
    lon: float
    altitude: float
    v_enu: tuple[float, float, float]

    def state(self, body: Body) -> tuple[np.ndarray, np.ndarray]:
        """(position, velocity) in the body frame."""
        p, n = body.surface_point(self.lat, self.lon)
        east, north, up = local_frame(n)
        ve, vn, vu = self.v_enu
        return p + self.altitude * n, ve * east + vn * north + vu * up


def circular_speed(body: Body, lat: float, lon: float) -> float:
    """sqrt(GM / r) at the surface point (m/s): the speed scale of releases there."""
    p, _ = body.surface_point(lat, lon)
    return math.sqrt(body.gm / float(np.linalg.norm(p)))


def velocity_enu(mode: str, speed: float, azimuth_deg: float, elevation_deg: float) -> tuple[float, float, float]:
    """Velocity (east, north, up): ``mode`` "rest" (zero), "grazing" (level), "down" (into the surface:
    elevation forced below the horizon), or "any" (the given elevation)."""
    if mode == "rest":
        return (0.0, 0.0, 0.0)
    el = {"grazing": 0.0, "down": -abs(elevation_deg) or -90.0, "any": elevation_deg}[mode]
    az, el = math.radians(azimuth_deg), math.radians(el)
    return (speed * math.cos(el) * math.sin(az), speed * math.cos(el) * math.cos(az), speed * math.sin(el))


@dataclass(frozen=True)
class Options:
    """The options of one release, as passed to :func:`tmgym.sim.simulate` (SI units).

    ``caps``: the per-trajectory budgets (see :func:`budget_keywords`); ``record``: impacts stored (all of
    them must be, for every rule to be checked).
    """

    restitution: float
    friction: float = 0.0
    scale_height: float = 0.02
    max_time: float = 86_400.0
    impact_tolerance: float = 1e-9
    caps: tuple[tuple[str, int], ...] = ()
    record: int = 4096

    def keywords(self) -> dict:
        """Keywords for simulate / simulate_batch (all but restitution)."""
        return dict(friction=self.friction, scale_height=self.scale_height, max_time=self.max_time,
                    impact_tolerance=self.impact_tolerance, max_recorded_impacts=self.record, **dict(self.caps))

    def cap(self, name: str, default: int) -> int:
        return dict(self.caps).get(name, default)


def run_release(body: Body, position, velocity, opts: Options):
    """One release through the public API."""
    return simulate(body, position, velocity, opts.restitution, **opts.keywords())


def reproducer(spec: BodySpec, position, velocity, opts: Options) -> str:
    """A line of Python that repeats this release."""
    kw = ", ".join(f"{k}={v!r}" for k, v in opts.keywords().items())
    pos = [float(x) for x in np.asarray(position)]
    vel = [float(x) for x in np.asarray(velocity)]
    return f"simulate({spec.code()}, {pos!r}, {vel!r}, restitution={opts.restitution!r}, {kw})"


# --- the rules -----------------------------------------------------------------------------------------


class SurfaceOracle:
    """Distance to a body's surface and inside test, independent of the compiled kernels.

    Ellipsoid: the first-order distance F / |grad F| of F = sqrt(sum x_i^2 / a_i^2) - 1, whose error is
    O(d^2 / curvature radius) - below 1e-15 m at the 1e-9 m the engine aims for. Polyhedron: trimesh's
    closest point on the mesh (unsigned) and its ray-based containment test for the sign.
    """

    def __init__(self, body: Body):
        self.body = body
        if isinstance(body, Ellipsoid):
            self.axes = np.asarray(body.semi_axes)
            self.mesh = None
        elif isinstance(body, Polyhedron):
            self.mesh = body.to_trimesh()
        else:
            raise TypeError(f"no surface oracle for {type(body).__name__}")

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Unsigned distance (m) from (N, 3) points to the surface."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        if self.mesh is None:
            q = pts / self.axes**2
            s = np.sqrt(np.sum((pts / self.axes) ** 2, axis=1))
            return np.abs((s - 1.0) * s / np.linalg.norm(q, axis=1))
        _, dist, _ = trimesh.proximity.closest_point(self.mesh, pts)
        return np.asarray(dist)

    def normal(self, points: np.ndarray) -> np.ndarray:
        """Outward unit normal (N, 3): the ellipsoid's gradient direction, or the nearest facet's normal."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        if self.mesh is None:
            q = pts / self.axes**2
            return q / np.linalg.norm(q, axis=1, keepdims=True)
        _, _, tri = trimesh.proximity.closest_point(self.mesh, pts)
        return np.asarray(self.mesh.face_normals[tri])

    def contact_normals(self, point: np.ndarray, radius: float) -> np.ndarray:
        """Outward unit normals (K, 3) of every facet within ``radius`` (m) of one point: the facets that can
        carry a marker resting there (one on a facet, two in a crease, more in a pit); the ellipsoid has one."""
        pt = np.asarray(point, dtype=float).reshape(1, 3)
        if self.mesh is None:
            return self.normal(pt)
        near = self.mesh.triangles_center - pt
        # a facet's points lie within its circumradius of its centre: test only those that can be in reach
        reach = np.linalg.norm(self.mesh.triangles - self.mesh.triangles_center[:, None, :], axis=2).max(axis=1)
        cand = np.flatnonzero(np.linalg.norm(near, axis=1) <= reach + radius)
        closest = trimesh.triangles.closest_point(self.mesh.triangles[cand], np.repeat(pt, len(cand), axis=0))
        hit = cand[np.linalg.norm(closest - pt, axis=1) <= radius]
        return np.asarray(self.mesh.face_normals[hit])

    def inside(self, points: np.ndarray, tolerance: float) -> np.ndarray:
        """True for points more than ``tolerance`` inside the body."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        if self.mesh is None:
            return (np.sum((pts / self.axes) ** 2, axis=1) < 1.0) & (self.distance(pts) > tolerance)
        far = self.distance(pts) > tolerance
        out = np.zeros(len(pts), bool)
        if far.any():
            out[far] = self.mesh.contains(pts[far])
        return out


@functools.lru_cache(maxsize=8)
def surface_oracle(body: Body) -> SurfaceOracle:
    """The body's :class:`SurfaceOracle`, kept for the next release on the same body (trimesh's search tree of a
    mesh is built on its first query)."""
    return SurfaceOracle(body)


def _finite(x) -> bool:
    return bool(np.all(np.isfinite(x)))


def rule_of(violation: str) -> str:
    """The rule a violation message names (its text before the first colon)."""
    return violation.split(":", 1)[0]


def _normal_load(body: Body, point: np.ndarray, normal: np.ndarray, v_out: np.ndarray) -> float:
    """The settling rule's normal acceleration (m/s^2) after an impact: g_n, the effective gravity along -n; where
    g_n <= 0 (centrifugal beats gravity along n) the documented rule adds the Coriolis term of the rebound velocity,
    -2 omega (n_x v_y - n_y v_x)."""
    gn = float(-normal @ body.effective_gravity(point))
    if gn <= 0.0:
        gn -= 2.0 * body.omega * float(normal[0] * v_out[1] - normal[1] * v_out[0])
    return gn


def _apex(body: Body, point: np.ndarray, normal: np.ndarray, v_out: np.ndarray) -> tuple[float, float]:
    """(normal acceleration of the rule, expected rebound apex (m)) after an impact; apex inf where it is <= 0."""
    gn = _normal_load(body, point, normal, v_out)
    vn = float(normal @ v_out)
    return gn, (vn * vn / (2.0 * gn) if gn > 0.0 else math.inf)


def _tail(body: Body, imp, e: float) -> float:
    """Duration (s) of the geometric series of hops after an impact, 2 n.v' / (g_n (1 - e))."""
    gn = _normal_load(body, imp.point, imp.normal, imp.velocity_out)
    return 2.0 * float(imp.normal @ imp.velocity_out) / (gn * (1.0 - e))


def _tail_passes(body: Body, opts: Options, r) -> bool:
    """Whether a time-out before max_time is the documented one: the run ended at its last impact, which meets
    the settling rule, and that impact's tail of hops would end after max_time (so the marker is not at rest by
    then). Where g_n <= 0 the rule's normal acceleration includes the Coriolis term (:func:`_normal_load`)."""
    if r.n_impacts == 0 or len(r.impact_table) < r.n_impacts:
        return False
    imp = r.impacts[-1]
    if imp.time != r.final_time:
        return False
    gn, apex = _apex(body, imp.point, imp.normal, imp.velocity_out)
    if gn <= 0.0:
        return True
    return apex < opts.scale_height and imp.time + _tail(body, imp, opts.restitution) > opts.max_time


def violations(body: Body, oracle: SurfaceOracle, opts: Options, r, escape_radius: float | None = None) -> list[str]:
    """Every documented rule that result ``r`` (a SimulationResult) of a release with ``opts`` breaks.

    Each message starts with the rule's name and a colon (:func:`rule_of`).
    """
    bad = _field_rules(body, opts, r, escape_radius)
    if bad:
        return bad  # the rest reads fields that must be finite
    if oracle.inside(r.final_position, opts.impact_tolerance)[0]:
        bad.append(f"inside-body: final position {r.final_position.tolist()} ({r.status})")
    bad += _impact_rules(oracle, opts, r)
    bad += _settling_rules(body, oracle, opts, r) if r.settled else _unsettled_rules(body, opts, r)
    return bad


def _field_rules(body: Body, opts: Options, r, escape_radius: float | None) -> list[str]:
    """Status, finiteness, time limits, budgets and the escape rule."""
    if r.status not in DOCUMENTED_STATUSES:
        return [f"status: {r.status!r} is not one of {sorted(DOCUMENTED_STATUSES)}"]
    bad: list[str] = []
    for name in ("final_position", "final_velocity", "final_time", "sliding_time", "sliding_distance"):
        if not _finite(getattr(r, name)):
            bad.append(f"not-finite: {name} = {getattr(r, name)!r} ({r.status})")
    if math.isfinite(r.settling_time) != r.settled:
        bad.append(f"settling-time-iff-settled: settling_time {r.settling_time!r} with status {r.status!r}")
    has_impact = r.n_impacts > 0
    if _finite(r.first_impact) != has_impact or math.isfinite(r.first_impact_time) != has_impact:
        bad.append(f"first-impact-iff-impacts: first impact {r.first_impact.tolist()} at {r.first_impact_time!r} "
                   f"with n_impacts={r.n_impacts}")
    t_max = float(np.nextafter(opts.max_time, math.inf))
    if r.settled and not r.settling_time <= t_max:
        bad.append(f"settling-after-max-time: settling_time {r.settling_time!r} > max_time {opts.max_time!r}")
    elif not r.final_time <= t_max:
        bad.append(f"final-time-after-max-time: final_time {r.final_time!r} > max_time {opts.max_time!r} "
                   f"({r.status})")
    max_steps = opts.cap("max_steps", SIMULATE_DEFAULTS.get("max_steps", 200_000))
    max_impacts = opts.cap("max_impacts", SIMULATE_DEFAULTS.get("max_impacts", 1 << 62))
    if r.n_steps > max_steps:
        bad.append(f"steps-over-budget: n_steps {r.n_steps} > max_steps {max_steps}")
    if r.n_impacts > max_impacts:
        bad.append(f"impacts-over-budget: n_impacts {r.n_impacts} > max_impacts {max_impacts}")
    if r.status == "timeout" and r.final_time < opts.max_time * (1.0 - 1e-12) and not _tail_passes(body, opts, r):
        if HAS_BUDGET_STATUS or r.n_steps < max_steps:  # the old engine ends a spent step budget "timeout" too
            bad.append(f"timeout-before-max-time: final_time {r.final_time!r} < max_time {opts.max_time!r} "
                       f"after {r.n_steps} of {max_steps} steps")
    if r.status == "budget" and not (r.n_steps >= max_steps or r.n_impacts >= max_impacts or r.sliding_time > 0.0):
        bad.append(f"budget-not-spent: {r.n_steps} of {max_steps} steps, {r.n_impacts} of {max_impacts} impacts, "
                   f"no slide")
    if r.status == "escaped" and _finite(r.final_position) and _finite(r.final_velocity):
        p, v = r.final_position, r.final_velocity
        dist = float(np.linalg.norm(p))
        v_inertial = v + body.omega * np.array([-p[1], p[0], 0.0])
        energy = 0.5 * float(v_inertial @ v_inertial) - body.gm / dist
        esc = 10.0 * body.bounding_radius if escape_radius is None else escape_radius
        if not (dist > esc and energy > 0.0):
            bad.append(f"escape-rule: escaped at r={dist!r} m (escape_radius {esc!r} m) with two-body energy "
                       f"{energy!r} m^2/s^2")
    if opts.friction == 0.0 and (r.sliding_time != 0.0 or r.sliding_distance != 0.0):
        bad.append(f"slide-without-friction: sliding_time {r.sliding_time!r}, sliding_distance {r.sliding_distance!r}")
    return bad


def _impact_rules(oracle: SurfaceOracle, opts: Options, r) -> list[str]:
    """Every recorded impact: on the surface, in time order, and eq. (4) with the Coulomb impulse."""
    table = r.impact_table
    if len(table) != min(r.n_impacts, opts.record):
        return [f"impacts-recorded: {len(table)} of {r.n_impacts} with max_recorded_impacts={opts.record}"]
    if len(table) == 0:
        return []
    if not _finite(table):
        return [f"impact-not-finite: {table[~np.all(np.isfinite(table), axis=1)][0].tolist()}"]
    bad: list[str] = []
    times = table[:, 0]
    if times[0] < 0.0 or np.any(np.diff(times) < 0.0) or times[-1] > float(np.nextafter(opts.max_time, math.inf)):
        bad.append(f"impact-times: out of order or outside [0, max_time]: {times[:3]} ... {times[-3:]}")
    if not (np.array_equal(table[0, 1:4], r.first_impact) and table[0, 0] == r.first_impact_time):
        bad.append(f"first-impact-mismatch: {r.first_impact.tolist()} at {r.first_impact_time!r} is not impact 0 "
                   f"{table[0, :4].tolist()}")
    # a point's coordinates resolve distances only to a few ulps of its radius (2.3e-13 m at 1.4 km): allow those
    slack = 8.0 * np.finfo(float).eps * np.linalg.norm(table[:, 1:4], axis=1)
    dist = oracle.distance(table[:, 1:4]) - slack
    k = int(np.argmax(dist))
    if dist[k] > opts.impact_tolerance:
        bad.append(f"impact-off-surface: impact {k} of {r.n_impacts} (t={times[k]!r} s) lies {dist[k]:.3g} m beyond "
                   f"rounding from the surface (impact_tolerance {opts.impact_tolerance:g} m)")
    if oracle.mesh is None:  # a facet normal is ambiguous at an edge; an ellipsoid's normal is not
        off = np.linalg.norm(oracle.normal(table[:, 1:4]) - table[:, 10:13], axis=1)
        k = int(np.argmax(off))
        if off[k] > REL:
            bad.append(f"impact-normal: impact {k}'s normal {table[k, 10:13].tolist()} is {off[k]:.3g} rad off the "
                       f"surface normal")
    for k, imp in enumerate(r.impacts):
        found = _impact_law(imp, opts.restitution, opts.friction)
        if found:
            return bad + [f"{msg} (impact {k} of {r.n_impacts})" for msg in found]
    return bad


def _impact_law(imp, e: float, mu: float) -> list[str]:
    """Eq. (4) with the Coulomb impulse at one recorded impact (rounding slack REL of the impact speed)."""
    bad = []
    n, v_in, v_out = imp.normal, imp.velocity_in, imp.velocity_out
    speed = float(np.linalg.norm(v_in))
    slack = REL * speed + 1e-300
    if np.linalg.norm(v_out) > speed * (1.0 + 1e-12) + 1e-300:
        bad.append(f"energy-gain: |v_out| {np.linalg.norm(v_out)!r} > |v_in| {speed!r} m/s")
    vn_in = float(n @ v_in)
    vt_in = float(np.linalg.norm(v_in - vn_in * n))
    vt_out = float(np.linalg.norm(v_out - (n @ v_out) * n))
    if vn_in < 0.0:
        if abs(n @ v_out + e * vn_in) > slack:
            bad.append(f"restitution-law: n.v_out {n @ v_out!r} != -e n.v_in {-e * vn_in!r} m/s")
        want = max(vt_in - mu * (1.0 + e) * -vn_in, 0.0)
        if abs(vt_out - want) > slack:
            bad.append(f"coulomb-law: |v_t,out| {vt_out!r} != max(|v_t,in| - mu (1+e) |v_n,in|, 0) = {want!r} m/s")
    elif np.linalg.norm(v_out - v_in) > slack:
        bad.append(f"grazing-exit: a crossing with n.v_in = {vn_in!r} >= 0 changed the velocity {v_in.tolist()} -> "
                   f"{v_out.tolist()}")
    return bad


def _first_trapping_impact(body: Body, opts: Options, imps) -> int | None:
    """Index of the first recorded impact whose rebound apex is below the scale height and after which the marker
    did not lift off a friction slide (None: none).

    With friction the hops of a trapping impact end in a slide, which lifts off where the surface stops pressing on
    the marker: a later impact is then allowed, no earlier than the end of the trapping impact's tail of hops."""
    for k, imp in enumerate(imps):
        if _apex(body, imp.point, imp.normal, imp.velocity_out)[1] < opts.scale_height * (1.0 - REL):
            lifted = (opts.friction > 0.0 and k + 1 < len(imps) and opts.restitution < 1.0
                      and imps[k + 1].time >= imp.time + _tail(body, imp, opts.restitution) * (1.0 - 1e-9))
            if not lifted:
                return k
    return None


def static_friction_load(acceleration: np.ndarray, normals: np.ndarray, friction: float) -> tuple[float, float, int]:
    """(unbalanced tangential load, friction that can hold it, facets that carry it) for a marker at rest.

    The contact facets' normal reactions lambda_k >= 0 balance as much of the effective gravity ``acceleration``
    as they can (non-negative least squares: -a ~ sum lambda_k n_k); what is left is tangent to every loaded facet
    and must be carried by friction, at most ``friction`` x sum lambda_k (shared between the facets in proportion to
    their loads). One facet gives the plain rule |a_t| <= mu (-a . n); a crease or pit, several.
    """
    lam, residual = scipy.optimize.nnls(np.asarray(normals, dtype=float).T, -np.asarray(acceleration, dtype=float))
    return float(residual), friction * float(lam.sum()), int(np.count_nonzero(lam))


def _settling_rules(body: Body, oracle: SurfaceOracle, opts: Options, r) -> list[str]:
    """A settled release settled by the rule, when and where the rule says, and (friction) at rest."""
    if r.n_impacts == 0:
        return ["settled-without-impact: status settled with no impact"]
    bad: list[str] = []
    imps = r.impacts
    complete = len(imps) == r.n_impacts  # else the last impact is not in the table: check what does not need it
    k = _first_trapping_impact(body, opts, imps)
    if k is not None and (k < len(imps) - 1 or not complete):
        bad.append(f"settled-late: impact {k} of {r.n_impacts} already met the settling rule, the marker flew on")
    if complete:
        bad += _last_impact_rules(body, opts, r, imps[-1])
    if opts.friction == 0.0:
        return bad
    if r.final_tangential_speed != 0.0:
        bad.append(f"slide-not-at-rest: settled with friction {opts.friction!r} but {r.final_tangential_speed!r} m/s "
                   f"left after a {r.sliding_time:.6g} s, {r.sliding_distance:.6g} m slide")
    d = float(oracle.distance(r.final_position)[0])
    if d > opts.impact_tolerance:
        bad.append(f"rest-off-surface: the rest point after the slide lies {d:.3g} m from the surface "
                   f"(impact_tolerance {opts.impact_tolerance:g} m)")
    a = body.effective_gravity(r.final_position)
    tangential, hold, k = static_friction_load(a, oracle.contact_normals(r.final_position, CONTACT_RADIUS),
                                               opts.friction)
    if not tangential <= hold * (1.0 + REL):
        bad.append(f"static-friction: at rest on {k} facet(s) where the unbalanced |a_t| {tangential:.6g} > "
                   f"mu N {hold:.6g} m/s^2")
    return bad


def _last_impact_rules(body: Body, opts: Options, r, last) -> list[str]:
    """The settling rule at the impact the marker settled at, the settling time, and (no friction) the rest point."""
    gn, apex = _apex(body, last.point, last.normal, last.velocity_out)
    if not apex < opts.scale_height * (1.0 + REL):
        return [f"settled-above-scale-height: the last rebound's apex is {apex:.6g} m >= scale_height "
                f"{opts.scale_height:g} m (g_n {gn:.6g} m/s^2)"]
    bad: list[str] = []
    tail = _tail(body, last, opts.restitution)
    want = last.time + tail + r.sliding_time
    if abs(r.settling_time - want) > REL * max(abs(want), 1.0):
        bad.append(f"settling-time-formula: settling_time {r.settling_time!r} != last impact {last.time!r} + tail "
                   f"{tail!r} + slide {r.sliding_time!r} s")
    if opts.friction == 0.0:
        if not np.array_equal(r.final_position, last.point):
            bad.append(f"rest-point: {r.final_position.tolist()} is not the last impact point {last.point.tolist()}")
        vt = float(np.linalg.norm(last.velocity_out - (last.normal @ last.velocity_out) * last.normal))
        if abs(r.final_tangential_speed - vt) > REL * np.linalg.norm(last.velocity_out) + 1e-300:
            bad.append(f"final-tangential-speed: {r.final_tangential_speed!r} != the last rebound's {vt!r} m/s")
    return bad


def _unsettled_rules(body: Body, opts: Options, r) -> list[str]:
    """A release that did not settle met the settling rule at no impact - except at its last, where the engine may
    stop short because the settling time (or the slide after it) would pass max_time or a budget ran out."""
    imps = r.impacts
    k = _first_trapping_impact(body, opts, imps)
    if k is None:
        return []
    if k == r.n_impacts - 1 and HAS_BUDGET_STATUS:
        if r.status == "budget" or opts.friction > 0.0:
            return []
        if r.status == "timeout" and imps[k].time + _tail(body, imps[k], opts.restitution) > opts.max_time * (1 - REL):
            return []
    return [f"unsettled-met-rule: impact {k} of {r.n_impacts} met the settling rule but the release ended {r.status!r}"]
