"""The paper's one-degree-of-freedom bag-of-balls marker (its Fig. 8), simulated exactly event by event.

n equal balls (diameter d, mass m_b) sit in a line inside a rigid bag (inner length L, mass M) that falls
onto flat ground with speed V; every body starts with velocity -V. Balls hit each other and the bag's
walls with restitution ``e_ball`` (``e_wall`` for the walls if given), the bag hits the ground with
``e_bag``. Between collisions everything moves at constant velocity: the impact is modelled in free
space, as in the drop-tower tests and as the instantaneous impacts of the surface model assume, so no
fixed time step is needed and every collision time is exact. The run ends once the bag can never
reach the ground again: the centre of mass rises at a constant v_cm > 0 and is higher than the
greatest height it can have above the bag's bottom. The total restitution is e_T = v_cm / V.

Simultaneous contacts (bodies touching when an event happens, e.g. a stack of balls resting on the
bottom wall as the bag lands) are resolved as a sequence of binary collisions, sweeping the contacts
from the ground upwards (ground-bag, bottom wall-ball 1, ball 1-ball 2, ..., ball n-top wall) and
repeating the sweep until no touching pair approaches (sequential impulses). A stack that is still
ringing after 2 (n + 2) sweeps, or after 3 sweeps that all stayed below ``merge_speed_ratio * V``, is
resolved at once as perfectly inelastic: each group of touching, approaching bodies takes its
common (momentum-conserving) velocity and a group pressed into the ground stops. Touching pairs that close
at no more than ``rest_speed_ratio * V`` count as resting contact and get no impulse: this ends
inelastic collapse (infinitely many collisions in finite time) and the endless geometric convergence
of the sweeps over a stack resting on the ground. It changes the centre-of-mass speed by at most that
speed, so e_T by at most ``rest_speed_ratio``, and lets bodies overlap by at most that speed times the
remaining time (nanometres).

Without gravity and with every length fixed, e_T does not depend on V (velocities scale, times scale
inversely), so ``impact_speed`` only sets the time axis of the recorded run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numba import njit

ARRANGEMENTS = ("even", "bottom", "top", "random")

# Kernel exit codes.
_DONE = 0
_TOO_MANY_EVENTS = 1
# Sweeps of sequential impulses allowed at one instant, per body, before a ringing stack is merged.
_MAX_SWEEPS_PER_BODY = 2
# Most collisions kept by record=True.
_MAX_RECORDED = 1_000_000


@njit(cache=True)
def _gap(c: int, z: np.ndarray, radius: float, length: float, n: int) -> float:
    if c == 0:
        return z[0]
    if c == 1:
        return z[1] - radius - z[0]
    if c <= n:
        return z[c] - z[c - 1] - 2.0 * radius
    return z[0] + length - radius - z[n]


@njit(cache=True)
def _pair(c: int, n: int):
    """Lower and upper body of internal contact c (body 0 is the bag, 1..n the balls)."""
    if c == 1:
        return 0, 1
    if c <= n:
        return c - 1, c
    return n, 0


@njit(cache=True)
def _approach(c: int, v: np.ndarray, n: int) -> float:
    """Closing speed of contact c (> 0 when the gap shrinks)."""
    if c == 0:
        return -v[0]
    lo, up = _pair(c, n)
    return v[lo] - v[up]


@njit(cache=True)
def _record(k, t, c, z, v_before, v, rec_t, rec_c, rec_z, rec_vb, rec_va):
    if k < rec_t.shape[0]:
        rec_t[k] = t
        rec_c[k] = c
        rec_z[k, :] = z
        rec_vb[k, :] = v_before
        rec_va[k, :] = v


@njit(cache=True)
def _find(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@njit(cache=True)
def _merge_groups(mass, z, v, radius, length, n, n_contacts, tol_gap, tol_speed, t, n_events, max_events,
                  rec_t, rec_c, rec_z, rec_vb, rec_va):
    """Resolve a ringing instant: merge touching, approaching bodies into groups moving at their
    common (momentum-weighted) velocity; a group pressed into the ground is stopped. Returns n_events."""
    parent = np.arange(n + 1)
    v_before = np.empty_like(v)
    p_sum = np.zeros(n + 1)
    m_sum = np.zeros(n + 1)
    for _ in range(2 * n + 4):
        merged = False
        for c in range(1, n_contacts):
            if _gap(c, z, radius, length, n) <= tol_gap and _approach(c, v, n) > tol_speed:
                lo, up = _pair(c, n)
                a = _find(parent, lo)
                b = _find(parent, up)
                if a != b:
                    parent[b] = a
                merged = True
        if merged:
            v_before[:] = v
            p_sum[:] = 0.0
            m_sum[:] = 0.0
            for i in range(n + 1):
                r = _find(parent, i)
                p_sum[r] += mass[i] * v[i]
                m_sum[r] += mass[i]
            for i in range(n + 1):
                r = _find(parent, i)
                v[i] = p_sum[r] / m_sum[r]
            _record(n_events, t, -1, z, v_before, v, rec_t, rec_c, rec_z, rec_vb, rec_va)
            n_events += 1
        stopped = False
        if z[0] <= tol_gap and -v[0] > tol_speed:
            v_before[:] = v
            g = _find(parent, 0)
            for i in range(n + 1):
                if _find(parent, i) == g:
                    v[i] = 0.0
            _record(n_events, t, -2, z, v_before, v, rec_t, rec_c, rec_z, rec_vb, rec_va)
            n_events += 1
            stopped = True
        if (not merged and not stopped) or n_events >= max_events:
            break
    return n_events


@njit(cache=True)
def _run(mass, z, v, radius, length, e_contact, e_ground, tol_gap, tol_speed, reach, max_events, max_sweeps,
         merge_speed, rec_t, rec_c, rec_z, rec_vb, rec_va):
    """Event loop. z, v are updated in place. Returns (code, n_events, n_ground, t_end, v_cm)."""
    n = z.shape[0] - 1
    n_contacts = n + 2 if n > 0 else 1
    total_mass = 0.0
    for i in range(n + 1):
        total_mass += mass[i]
    t = 0.0
    n_events = 0
    n_ground = 0
    v_before = np.empty_like(v)
    while True:
        # Resolve every touching, approaching pair at this instant, sweeping upwards until none is left.
        changed = True
        sweeps = 0
        w_sweep = math.inf
        while changed:
            changed = False
            sweeps += 1
            # A stack still ringing after a few sweeps, slowly (or after very many), is merged.
            if sweeps > max_sweeps or (sweeps > 3 and w_sweep < merge_speed):
                n_events = _merge_groups(mass, z, v, radius, length, n, n_contacts, tol_gap, tol_speed, t, n_events,
                                         max_events, rec_t, rec_c, rec_z, rec_vb, rec_va)
                if n_events >= max_events:
                    return _TOO_MANY_EVENTS, n_events, n_ground, t, 0.0
                break
            w_sweep = 0.0
            for c in range(n_contacts):
                if _gap(c, z, radius, length, n) > tol_gap:
                    continue
                w = _approach(c, v, n)
                if w <= tol_speed:
                    continue
                w_sweep = max(w_sweep, w)
                v_before[:] = v
                if c == 0:
                    v[0] = e_ground * w
                    n_ground += 1
                else:
                    lo, up = _pair(c, n)
                    impulse = (1.0 + e_contact[c]) * w / (1.0 / mass[lo] + 1.0 / mass[up])
                    v[lo] -= impulse / mass[lo]
                    v[up] += impulse / mass[up]
                _record(n_events, t, c, z, v_before, v, rec_t, rec_c, rec_z, rec_vb, rec_va)
                n_events += 1
                changed = True
                if n_events >= max_events:
                    return _TOO_MANY_EVENTS, n_events, n_ground, t, 0.0
        # Centre of mass and the next collision.
        p = 0.0
        zc = 0.0
        for i in range(n + 1):
            p += mass[i] * v[i]
            zc += mass[i] * z[i]
        v_cm = p / total_mass
        zc = zc / total_mass
        t_next = math.inf
        for c in range(n_contacts):
            w = _approach(c, v, n)
            if w > tol_speed:
                dt = _gap(c, z, radius, length, n) / w
                if dt < t_next:
                    t_next = dt
        if v_cm > 0.0:
            # The bag's bottom is never lower than zc - reach: once zc > reach it cannot touch the ground.
            t_free = max(0.0, (reach - zc) / v_cm)
            if t_free <= t_next:
                for i in range(n + 1):
                    z[i] += v[i] * t_free
                return _DONE, n_events, n_ground, t + t_free, v_cm
        if t_next == math.inf:  # everything at rest on the ground (v_cm <= 0 only by rounding)
            return _DONE, n_events, n_ground, t, 0.0
        dt = max(t_next, 0.0)
        for i in range(n + 1):
            z[i] += v[i] * dt
        t += dt


@dataclass(frozen=True)
class MarkerImpact:
    """One simulated impact of the bag-of-balls marker.

    e_total: total restitution v_cm / V. duration: s from touchdown until the bag can no longer reach
    the ground. n_collisions: binary collisions (ground contacts included); n_ground_contacts: bag-ground
    ones. masses (n+1,): bag first, then balls bottom to top. initial_positions (n+1,): bag bottom (m,
    ground at 0) then ball centres. final_velocities (n+1,). The ``events`` arrays (one row per binary
    collision, empty unless recorded): event_time (K,), event_contact (K,) (0 ground-bag, 1 bottom wall-
    ball 1, k ball k-1-ball k, n+1 ball n-top wall; -1 a ringing stack merged into groups, -2 a merged
    group stopped by the ground), event_positions (K, n+1), velocities_before/after (K, n+1).
    """

    e_total: float
    duration: float
    n_collisions: int
    n_ground_contacts: int
    impact_speed: float
    bag_length: float
    ball_diameter: float
    masses: np.ndarray
    initial_positions: np.ndarray
    final_positions: np.ndarray
    final_velocities: np.ndarray
    event_time: np.ndarray
    event_contact: np.ndarray
    event_positions: np.ndarray
    velocities_before: np.ndarray
    velocities_after: np.ndarray

    @property
    def n_balls(self) -> int:
        return self.masses.shape[0] - 1

    def positions_at(self, times) -> np.ndarray:
        """Positions (T, n+1) at the given times (s), exact (piecewise linear between recorded events)."""
        if self.event_time.size == 0 and self.n_collisions > 0:
            raise ValueError("positions_at needs a run made with record=True")
        t = np.atleast_1d(np.asarray(times, dtype=float))
        if not np.all(np.isfinite(t)) or np.any(t < 0.0) or np.any(t > self.duration * (1 + 1e-12)):
            raise ValueError(f"times must lie in [0, duration={self.duration:.6g} s]")
        # Knots: (time, positions, velocities after) at t=0 before any collision and after each one.
        knot_t = np.concatenate([[0.0], self.event_time])
        knot_z = np.vstack([self.initial_positions[None, :], self.event_positions])
        v0 = np.full(self.n_balls + 1, -self.impact_speed)
        knot_v = np.vstack([v0[None, :], self.velocities_after])
        idx = np.searchsorted(knot_t, t, side="right") - 1
        return knot_z[idx] + knot_v[idx] * (t - knot_t[idx])[:, None]


def _check_unit(value: float, name: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and 0.0 <= v <= 1.0):
        raise ValueError(f"{name} must lie in [0, 1], got {value!r}")
    return v


def _check_pos(value: float, name: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def _free_fractions(n_balls: int, arrangement, seed) -> np.ndarray:
    """Share of the bag's free length in each of the n+1 spaces (below ball 1, ..., above ball n)."""
    k = n_balls + 1
    if isinstance(arrangement, str):
        if arrangement == "even":
            return np.full(k, 1.0 / k)
        if arrangement == "bottom":  # balls stacked on the bottom wall, all free space above
            f = np.zeros(k)
            f[-1] = 1.0
            return f
        if arrangement == "top":  # balls stacked against the top wall
            f = np.zeros(k)
            f[0] = 1.0
            return f
        if arrangement == "random":
            rng = np.random.default_rng(seed)
            return rng.dirichlet(np.ones(k))
        raise ValueError(f"arrangement must be one of {ARRANGEMENTS} or {k} non-negative weights, got {arrangement!r}")
    w = np.asarray(arrangement, dtype=float)
    if w.shape != (k,) or not np.all(np.isfinite(w)) or np.any(w < 0.0) or w.sum() <= 0.0:
        raise ValueError(f"arrangement weights must be {k} finite non-negative numbers with a positive sum "
                         f"(one per space between bottom wall, balls and top wall), got {arrangement!r}")
    return w / w.sum()


def simulate_marker_impact(n_balls: int, e_ball: float, e_bag: float, *, ball_mass: float = 0.01,
                           bag_mass: float = 0.01, ball_diameter: float = 0.01, gap: float = 0.002,
                           arrangement: str | Sequence[float] = "even", seed: int | None = None,
                           e_wall: float | None = None, impact_speed: float = 0.1,
                           rest_speed_ratio: float = 1e-9, merge_speed_ratio: float = 1e-6,
                           max_events: int = 20_000_000,
                           record: bool = False) -> MarkerImpact:
    """Simulate one touchdown of the bag-of-balls marker and return the whole run.

    n_balls >= 0 equal balls (mass ``ball_mass`` kg, diameter ``ball_diameter`` m) in a bag of mass
    ``bag_mass`` kg whose inner length is n d + (n + 1) ``gap``: the free length (n+1) gap is shared
    among the n+1 spaces by ``arrangement`` ("even", "bottom" = stacked on the bottom wall, "top",
    "random" = uniform on the simplex, drawn from ``seed``; or n+1 weights). ``e_ball``: ball-ball
    restitution, also ball-wall unless ``e_wall`` is given; ``e_bag``: bag-ground. ``impact_speed``
    (m/s) only scales time. ``record`` keeps every collision (for plots and checks; at most 1e6).
    ``rest_speed_ratio`` and ``merge_speed_ratio`` (times V) are the resting-contact and ringing-stack
    thresholds of the module docstring; ``max_events`` bounds the work (RuntimeError beyond it).
    """
    if isinstance(n_balls, bool) or int(n_balls) != n_balls or n_balls < 0:
        raise ValueError(f"n_balls must be an integer >= 0, got {n_balls!r}")
    n = int(n_balls)
    e_ball = _check_unit(e_ball, "e_ball")
    e_bag = _check_unit(e_bag, "e_bag")
    e_wall = e_ball if e_wall is None else _check_unit(e_wall, "e_wall")
    ball_mass = _check_pos(ball_mass, "ball_mass")
    bag_mass = _check_pos(bag_mass, "bag_mass")
    ball_diameter = _check_pos(ball_diameter, "ball_diameter")
    gap = _check_pos(gap, "gap")
    impact_speed = _check_pos(impact_speed, "impact_speed")
    rest = float(rest_speed_ratio)
    if not (math.isfinite(rest) and 1e-14 <= rest <= 1e-3):
        raise ValueError(f"rest_speed_ratio must lie in [1e-14, 1e-3], got {rest_speed_ratio!r}")
    merge = float(merge_speed_ratio)
    if not (math.isfinite(merge) and rest <= merge <= 1e-2):
        raise ValueError(f"merge_speed_ratio must lie in [rest_speed_ratio, 1e-2], got {merge_speed_ratio!r}")
    if int(max_events) != max_events or max_events < 1:
        raise ValueError(f"max_events must be an integer >= 1, got {max_events!r}")

    radius = 0.5 * ball_diameter
    free = (n + 1) * gap
    length = n * ball_diameter + free
    spaces = _free_fractions(n, arrangement, seed) * free
    z = np.empty(n + 1)
    z[0] = 0.0  # bag bottom touches the ground at t = 0
    if n:
        z[1:] = spaces[:n].cumsum() + radius + ball_diameter * np.arange(n)
    z0 = z.copy()
    v = np.full(n + 1, -impact_speed)
    mass = np.full(n + 1, ball_mass)
    mass[0] = bag_mass
    e_contact = np.full(n + 2, e_ball)
    e_contact[1] = e_wall
    e_contact[-1] = e_wall
    # Highest the centre of mass can sit above the bag bottom: balls stacked against the top wall.
    top_stack = length - radius - ball_diameter * np.arange(n)[::-1]
    reach = (bag_mass * 0.5 * length + ball_mass * top_stack.sum()) / mass.sum()
    scale = length
    rows = min(int(max_events), _MAX_RECORDED) if record else 0
    rec_t = np.empty(rows)
    rec_c = np.empty(rows, dtype=np.int64)
    rec_z = np.empty((rows, n + 1))
    rec_vb = np.empty((rows, n + 1))
    rec_va = np.empty((rows, n + 1))
    code, n_events, n_ground, t_end, v_cm = _run(
        mass, z, v, radius, length, e_contact, e_bag, 1e-12 * scale, rest * impact_speed, reach, int(max_events),
        _MAX_SWEEPS_PER_BODY * (n + 2), merge * impact_speed, rec_t, rec_c, rec_z, rec_vb, rec_va)
    if code == _TOO_MANY_EVENTS:
        raise RuntimeError(f"marker impact did not finish within max_events={max_events} collisions; "
                           "raise max_events or merge_speed_ratio")
    if record and n_events > rows:
        raise RuntimeError(f"the run had {n_events} collisions, more than the {rows} that record=True keeps")
    k = n_events if record else 0
    return MarkerImpact(
        e_total=float(v_cm / impact_speed), duration=float(t_end), n_collisions=int(n_events),
        n_ground_contacts=int(n_ground), impact_speed=impact_speed, bag_length=float(length),
        ball_diameter=ball_diameter, masses=mass, initial_positions=z0, final_positions=z.copy(),
        final_velocities=v.copy(), event_time=rec_t[:k].copy(), event_contact=rec_c[:k].copy(),
        event_positions=rec_z[:k].copy(), velocities_before=rec_vb[:k].copy(), velocities_after=rec_va[:k].copy())


def total_restitution(n_balls: int, e_ball: float, e_bag: float, **kwargs) -> float:
    """Total restitution e_T of the bag-of-balls marker (rebound over impact speed of its centre of mass).

    Same parameters as :func:`simulate_marker_impact` (which returns the details of the run).
    """
    return simulate_marker_impact(n_balls, e_ball, e_bag, **kwargs).e_total
